// Signed policy files (policy/policy_signature.hpp) on real files: a good signature verifies
// (and `openssl pkeyutl` agrees); every other pair is refused with a message saying what is
// wrong — a flipped byte in the policy or in the signature, another key's signature, a
// truncated, empty, huge or non-hex signature, a missing FILE.sig, experiment A's policy with
// B's signature; key files that are garbage, of another algorithm, truncated, or the wrong half.
#include <gtest/gtest.h>
#include <openssl/err.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"

namespace activesense {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("activesense-sig-test-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

fs::path write_file(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
  return path;
}

// The path single-quoted for /bin/sh (built with append: GCC 12 warns a false -Wrestrict on
// "'" + s + "'").
std::string quoted(const fs::path& path) {
  std::string out(1, '\'');
  out.append(path.string()).push_back('\'');
  return out;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

PolicySigningKey key_of(char fill) { return PolicySigningKey::from_seed(std::string(32, fill)).value(); }

std::string policy_text(const std::string& experiment, std::int64_t version) {
  PolicyFile f;
  f.experiment = experiment;
  f.policy_version = version;
  for (int i = 0; i < f.policy.basis.size(); ++i) f.policy.weights.push_back(0.01 * i - 0.3);
  return policy_to_json(f).dump(2) + "\n";
}

// FILE and FILE.sig as the API serves them and `policy pull` writes them.
fs::path write_signed(const fs::path& dir, const std::string& name, const std::string& bytes,
                      const PolicySigningKey& key) {
  const fs::path path = write_file(dir / name, bytes);
  write_file(signature_path(path.string()), key.signature_line(bytes) + "\n");
  return path;
}

// Runs `call` with an error of the caller's own already in this thread's OpenSSL queue: what the
// call adds (a failed PEM read leaves "DECODER routines::unsupported") must be gone afterwards,
// and the caller's error still there, alone (SSL_get_error would read a leftover as its own).
template <class F>
void expect_openssl_queue_kept(F call, const std::string& what) {
  ERR_clear_error();
  ERR_raise(ERR_LIB_USER, 42);
  call();
  EXPECT_EQ(ERR_peek_last_error(), ERR_PACK(ERR_LIB_USER, 0, 42)) << what;
  EXPECT_EQ(ERR_get_error(), ERR_PACK(ERR_LIB_USER, 0, 42)) << what;
  EXPECT_EQ(ERR_peek_error(), 0ul) << what;
}

void expect_refused(const Result<PolicyFile>& r, const std::string& words, const std::string& what) {
  ASSERT_FALSE(r) << what << ": accepted";
  EXPECT_NE(r.error().find(words), std::string::npos) << what << ": " << r.error();
}

TEST(PolicySignature, AGoodSignatureVerifiesAndSaysWhoseKey) {
  const fs::path dir = fresh_dir("good");
  const PolicySigningKey key = key_of('k');
  const std::string bytes = policy_text("exp-aaaaaaaaaaaa", 3);
  const fs::path path = write_signed(dir, "policy.json", bytes, key);
  auto r = read_signed_policy_file(path.string(), key.public_key());
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ(r->experiment, "exp-aaaaaaaaaaaa");
  EXPECT_EQ(r->policy_version, 3);
  // With the bytes that verified, which `policy pull` takes its ETag from (not a second read of a
  // file that may have been replaced since): the file's exact bytes.
  auto with_bytes = read_signed_policy_bytes(path.string(), key.public_key());
  ASSERT_TRUE(with_bytes) << with_bytes.error();
  EXPECT_EQ(with_bytes->bytes, bytes);
  EXPECT_EQ(with_bytes->policy.policy_version, 3);
  EXPECT_FALSE(read_signed_policy_bytes(path.string(), key_of('o').public_key()));
  // The line: tag, format, algorithm, key id, sha256 and signature, each in its one spelling.
  const std::string line = key.signature_line(bytes);
  EXPECT_EQ(line.rfind("activesense-policy-signature 1 ed25519 " + key.public_key().key_id() + " ",
                       0),
            0u)
      << line;
  EXPECT_EQ(line.size(), std::string("activesense-policy-signature 1 ed25519 ").size() + 16 + 1 +
                             64 + 1 + 128);
  // Ed25519 is deterministic: the same bytes, the same line.
  EXPECT_EQ(key.signature_line(bytes), line);
  // Whitespace around the line (an editor's newline) is no change.
  EXPECT_TRUE(verify_signed_policy(bytes, "  " + line + "\r\n", key.public_key(), ""));
}

TEST(PolicySignature, OpensslAgreesThatTheSignatureIsOfTheExactBytes) {
  if (std::system("command -v openssl > /dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl CLI";
  const fs::path dir = fresh_dir("openssl");
  const PolicySigningKey key = PolicySigningKey::generate();
  const std::string bytes = policy_text("exp-aaaaaaaaaaaa", 1);
  const fs::path path = write_signed(dir, "policy.json", bytes, key);
  write_file(dir / "public.pem", key.public_key().pem());
  const std::string d = quoted(dir);
  // The README's command: the sixth field of FILE.sig, as bytes.
  ASSERT_EQ(std::system(("cut -d' ' -f6 " + d + "/policy.json.sig | xxd -r -p > " + d + "/sig.bin")
                            .c_str()),
            0);
  EXPECT_EQ(std::system(("openssl pkeyutl -verify -pubin -inkey " + d + "/public.pem -rawin -in " +
                         d + "/policy.json -sigfile " + d + "/sig.bin > /dev/null 2>&1")
                            .c_str()),
            0);
  // And a key the openssl CLI made is one the API can load (and its public half one a robot can).
  ASSERT_EQ(std::system(("openssl genpkey -algorithm ed25519 -out " + d + "/cli.key 2>/dev/null && "
                         "openssl pkey -in " + d + "/cli.key -pubout -out " + d + "/cli.pub")
                            .c_str()),
            0);
  auto cli_key = PolicySigningKey::read_pem_file((dir / "cli.key").string());
  ASSERT_TRUE(cli_key) << cli_key.error();
  auto cli_pub = PolicyPublicKey::read_pem_file((dir / "cli.pub").string());
  ASSERT_TRUE(cli_pub) << cli_pub.error();
  EXPECT_EQ(cli_pub->raw(), cli_key->public_key().raw());
}

TEST(PolicySignature, EveryBadPairIsRefusedWithAMessage) {
  const fs::path dir = fresh_dir("bad");
  const PolicySigningKey key = key_of('k'), other = key_of('o');
  const PolicyPublicKey& pub = key.public_key();
  const std::string bytes = policy_text("exp-aaaaaaaaaaaa", 3);
  const std::string line = key.signature_line(bytes);

  // A flipped byte in the body: the sha256 no longer matches (and the file is read again, then
  // refused as not belonging to this signature).
  {
    std::string changed = bytes;
    changed[changed.find("0.01") != std::string::npos ? changed.find("0.01") : 40] ^= 1;
    const fs::path p = write_file(dir / "flipped.json", changed);
    write_file(signature_path(p.string()), line + "\n");
    expect_refused(read_signed_policy_file(p.string(), pub), "the signature is of other bytes",
                   "flipped body byte");
    // In memory (what pull checks before it writes) the same.
    expect_refused(verify_signed_policy(changed, line, pub, "the API's answer"),
                   "the API's answer: the signature is of other bytes", "flipped body in memory");
  }
  // A body changed and its sha256 in the line updated to match: the signature itself fails.
  {
    std::string changed = bytes;
    changed.insert(changed.find("\"weights\""), " ");
    // The line's sha256 field (after "TAG 1 ed25519 KEY_ID ") from the changed bytes' line.
    const std::size_t sha_at = std::string("activesense-policy-signature 1 ed25519 ").size() + 17;
    std::string forged = line;
    forged.replace(sha_at, 64, key.signature_line(changed).substr(sha_at, 64));
    expect_refused(verify_signed_policy(changed, forged, pub, ""), "does not verify",
                   "sha256 updated, signature kept");
  }
  // A flipped byte in the signature (last hex digit changed).
  {
    std::string bad = line;
    bad.back() = bad.back() == '0' ? '1' : '0';
    expect_refused(verify_signed_policy(bytes, bad, pub, ""), "does not verify",
                   "flipped signature byte");
  }
  // A signature from another key: named by its key id.
  expect_refused(verify_signed_policy(bytes, other.signature_line(bytes), pub, ""),
                 "signed by key " + other.public_key().key_id() + ", not by the configured key " +
                     pub.key_id(),
                 "another key");
  // Another key that claims to be ours: the check itself fails.
  {
    std::string claimed = other.signature_line(bytes);
    claimed.replace(claimed.find(other.public_key().key_id()), 16, pub.key_id());
    expect_refused(verify_signed_policy(bytes, claimed, pub, ""), "does not verify",
                   "another key, our key id");
  }
  // Malformed lines.
  const std::vector<std::pair<std::string, std::string>> lines = {
      {"", "the signature is empty"},
      {" \n\t", "the signature is empty"},
      {line.substr(0, line.size() - 10), "not 128 lower-case hex digits"},
      {line + "00", "not 128 lower-case hex digits"},
      {line + " extra", "not an activesense policy signature"},
      {"activesense-policy-signature 1 ed25519", "not an activesense policy signature"},
      {std::string(5000, 'a'), "not an activesense policy signature"},
      {"gpg-signature " + line.substr(29), "not an activesense policy signature"},
      {"activesense-policy-signature 2" + line.substr(30), "signature format 2 is not supported"},
      {"activesense-policy-signature 1 rsa" + line.substr(38), "algorithm rsa is not supported"},
      {line.substr(0, line.size() - 128) + std::string(128, 'z'), "not 128 lower-case hex digits"},
      {line.substr(0, line.size() - 128) + std::string(86, 'Q'), "not 128 lower-case hex digits"},
      {line.substr(0, line.size() - 1) + "A", "not 128 lower-case hex digits"},
      {"activesense-policy-signature  1 ed25519 x y z", "not an activesense policy signature"},
  };
  for (const auto& [text, words] : lines)
    expect_refused(verify_signed_policy(bytes, text, pub, ""), words, "line '" + text.substr(0, 60) + "'");

  // Experiment A's policy with B's signature (both validly signed by the same key).
  {
    const std::string b_bytes = policy_text("exp-bbbbbbbbbbbb", 3);
    const fs::path a = write_file(dir / "a.json", bytes);
    write_file(signature_path(a.string()), key.signature_line(b_bytes) + "\n");
    expect_refused(read_signed_policy_file(a.string(), pub), "the signature is of other bytes",
                   "A with B's signature");
  }
  // Missing, empty, huge .sig files; a directory in its place.
  {
    const fs::path p = write_file(dir / "nosig.json", bytes);
    expect_refused(read_signed_policy_file(p.string(), pub), "has no signature", "missing .sig");
    write_file(signature_path(p.string()), "");
    expect_refused(read_signed_policy_file(p.string(), pub), "is empty", "empty .sig");
    write_file(signature_path(p.string()), line + std::string(1 << 20, ' '));
    expect_refused(read_signed_policy_file(p.string(), pub), "is larger than 1024 bytes",
                   "huge .sig");
    fs::remove(signature_path(p.string()));
    fs::create_directory(signature_path(p.string()));
    expect_refused(read_signed_policy_file(p.string(), pub), "is a directory", ".sig a directory");
  }
  // A signature without its policy file.
  {
    write_file(dir / "gone.json.sig", line + "\n");
    expect_refused(read_signed_policy_file((dir / "gone.json").string(), pub), "does not exist",
                   "policy missing");
  }
  // A validly signed file that is not a policy: verified, then refused by the policy reader.
  {
    const std::string junk = "{\"format\": \"something else\"}";
    expect_refused(verify_signed_policy(junk, key.signature_line(junk), pub, ""),
                   "not an activesense policy file", "signed non-policy");
    const std::string not_json = "\x01\x02 not json";
    expect_refused(verify_signed_policy(not_json, key.signature_line(not_json), pub, ""),
                   "not JSON", "signed non-JSON");
  }
}

TEST(PolicySignature, KeyFilesThatAreNotTheRightKeyAreRefused) {
  const fs::path dir = fresh_dir("keys");
  const PolicySigningKey key = key_of('k');
  const fs::path priv = write_file(dir / "signing.key", key.pem());
  const fs::path pub = write_file(dir / "public.pem", key.public_key().pem());
  ASSERT_TRUE(PolicySigningKey::read_pem_file(priv.string()));
  ASSERT_TRUE(PolicyPublicKey::read_pem_file(pub.string()));
  EXPECT_EQ(PolicyPublicKey::read_pem_file(pub.string())->key_id(), key.public_key().key_id());

  const auto pub_refused = [&](const std::string& text, const std::string& words) {
    const fs::path p = write_file(dir / "bad.pem", text);
    Result<PolicyPublicKey> r = Error{};
    expect_openssl_queue_kept([&] { r = PolicyPublicKey::read_pem_file(p.string()); },
                              "public key " + text.substr(0, 40));
    ASSERT_FALSE(r) << "accepted as a public key: " << text.substr(0, 80);
    EXPECT_NE(r.error().find(words), std::string::npos) << r.error();
    EXPECT_NE(r.error().find(p.string()), std::string::npos) << r.error();
  };
  const auto priv_refused = [&](const std::string& text, const std::string& words) {
    const fs::path p = write_file(dir / "bad.key", text);
    Result<PolicySigningKey> r = Error{};
    expect_openssl_queue_kept([&] { r = PolicySigningKey::read_pem_file(p.string()); },
                              "signing key " + text.substr(0, 40));
    ASSERT_FALSE(r) << "accepted as a signing key: " << text.substr(0, 80);
    EXPECT_NE(r.error().find(words), std::string::npos) << r.error();
  };
  const std::string pem = key.public_key().pem();
  pub_refused("garbage\x01\x02\n", "is not a PEM public key");
  pub_refused("", "is empty");
  pub_refused(std::string(100 << 10, 'A'), "is larger than");
  pub_refused(key.pem(), "holds a private key");
  // A body of the wrong length (a byte cut from the base64: 31 key bytes).
  pub_refused("-----BEGIN PUBLIC KEY-----\nMCowBQYDK2VwAyEAxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx\n"
              "-----END PUBLIC KEY-----\n",
              "is not a PEM public key");
  pub_refused(pem.substr(0, pem.size() / 2), "is not a PEM public key");
  // An RSA or EC public key is PEM, but not Ed25519.
  if (std::system("command -v openssl > /dev/null 2>&1") == 0) {
    const std::string d = quoted(dir);
    ASSERT_EQ(std::system(("openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out " +
                           d + "/ec.key 2>/dev/null && openssl pkey -in " + d +
                           "/ec.key -pubout -out " + d + "/ec.pub 2>/dev/null")
                              .c_str()),
              0);
    pub_refused(read_text(dir / "ec.pub"), "another algorithm");
    priv_refused(read_text(dir / "ec.key"), "another algorithm");
  }
  priv_refused(pem, "holds a public key");
  priv_refused("not a key", "is not an unencrypted PEM private key");
  priv_refused("", "is empty");
  EXPECT_EQ(PolicyPublicKey::read_pem_file((dir / "none.pem").string()).kind(),
            ErrorKind::kNotFound);
  EXPECT_FALSE(PolicyPublicKey::read_pem_file(dir.string()));
  EXPECT_FALSE(PolicySigningKey::from_seed("short"));
  EXPECT_FALSE(PolicyPublicKey::from_raw(std::string(33, 'x')));
}

// A named pipe given as a key, a signature or a policy file is refused at once: opening one
// blocks until someone writes to it, and hung `policy act` and the API's start (review of #17).
TEST(PolicySignature, APipeIsRefusedNotWaitedOn) {
  const fs::path dir = fresh_dir("fifo");
  const fs::path fifo = dir / "pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const auto key = PolicyPublicKey::read_pem_file(fifo.string());
  ASSERT_FALSE(key);
  EXPECT_NE(key.error().find("pipe"), std::string::npos) << key.error();
  const PolicySigningKey signer = key_of('p');
  const auto policy = read_signed_policy_file(fifo.string(), signer.public_key());
  ASSERT_FALSE(policy);
  const auto json_file = read_json_file(fifo.string(), "state");
  ASSERT_FALSE(json_file);
  EXPECT_NE(json_file.error().find("pipe"), std::string::npos) << json_file.error();
  // A good policy whose .sig is the pipe.
  const std::string bytes = policy_text("exp-aaaaaaaaaaaa", 3);
  const fs::path p = write_file(dir / "p.json", bytes);
  ASSERT_EQ(::mkfifo((dir / "p.json.sig").c_str(), 0600), 0);
  const auto with_pipe_sig = read_signed_policy_file(p.string(), signer.public_key());
  ASSERT_FALSE(with_pipe_sig);
  EXPECT_NE(with_pipe_sig.error().find("pipe"), std::string::npos) << with_pipe_sig.error();
}

TEST(PolicySignature, LoadOrMakeCreatesAPrivateFileOnceAndNeverReplacesABadOne) {
  const fs::path dir = fresh_dir("make");
  const fs::path path = dir / "api.signing-key";
  auto made = PolicySigningKey::load_or_make(path.string());
  ASSERT_TRUE(made) << made.error();
  struct stat st {};
  ASSERT_EQ(stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  auto again = PolicySigningKey::load_or_make(path.string());
  ASSERT_TRUE(again) << again.error();
  EXPECT_EQ(again->public_key().raw(), made->public_key().raw());
  // A file that is not a key is an error, and stays as it is.
  write_file(path, "damaged");
  auto bad = PolicySigningKey::load_or_make(path.string());
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("is not an unencrypted PEM private key"), std::string::npos)
      << bad.error();
  EXPECT_EQ(read_text(path), "damaged");
  // A directory that does not exist.
  auto nowhere = PolicySigningKey::load_or_make((dir / "no" / "key").string());
  ASSERT_FALSE(nowhere);
  EXPECT_NE(nowhere.error().find("cannot create signing key file"), std::string::npos);
}

// A reader between the writer's two renames (FILE replaced, FILE.sig not yet) sees a signature
// of other bytes and reads again: it gets the new pair, never a refusal or the mixed pair.
TEST(PolicySignature, AReaderBetweenTheTwoRenamesReadsAgain) {
  const fs::path dir = fresh_dir("renames");
  const PolicySigningKey key = key_of('k');
  const std::string v1 = policy_text("exp-aaaaaaaaaaaa", 1), v2 = policy_text("exp-aaaaaaaaaaaa", 2);
  const fs::path path = write_signed(dir, "policy.json", v1, key);
  write_file(path, v2);  // the first rename done, the second pending
  std::thread second([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    write_file(dir / "policy.json.sig.new", key.signature_line(v2) + "\n");
    fs::rename(dir / "policy.json.sig.new", signature_path(path.string()));
  });
  auto r = read_signed_policy_file(path.string(), key.public_key());
  second.join();
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ(r->policy_version, 2);
}

}  // namespace
}  // namespace activesense
