// Ed25519 signatures of policy files; see policy_signature.hpp.
#include "policy/policy_signature.hpp"

#include <fcntl.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>
#include <vector>

namespace activesense {
namespace {

constexpr std::size_t kKeyBytes = 32, kSignatureBytes = 64;
// A PEM key is under 200 bytes; a file far beyond that is not a key and is not read whole.
constexpr std::uintmax_t kMaxKeyFileBytes = 64 << 10;

struct PkeyFree {
  void operator()(EVP_PKEY* p) const { EVP_PKEY_free(p); }
};
struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct MdCtxFree {
  void operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }
};
using Pkey = std::unique_ptr<EVP_PKEY, PkeyFree>;
using Bio = std::unique_ptr<BIO, BioFree>;
using MdCtx = std::unique_ptr<EVP_MD_CTX, MdCtxFree>;

// A failed OpenSSL call leaves errors in the calling thread's queue, and a later unrelated call
// on that thread may read them as its own (SSL_get_error, which a robot's TLS client or the API's
// HTTPS threads call, looks at the queue first). Every entry point below that calls OpenSSL takes
// back what it added, failed or not, and leaves what was there before.
class OpenSslErrorScope {
 public:
  OpenSslErrorScope() { ERR_set_mark(); }
  ~OpenSslErrorScope() { ERR_pop_to_mark(); }
  OpenSslErrorScope(const OpenSslErrorScope&) = delete;
  OpenSslErrorScope& operator=(const OpenSslErrorScope&) = delete;
};

const unsigned char* bytes_of(std::string_view s) {
  return reinterpret_cast<const unsigned char*>(s.data());
}

// Lower-case hex of exactly `n` bytes (one spelling per value), else nothing.
std::optional<std::string> unhex(std::string_view text, std::size_t n) {
  if (text.size() != 2 * n) return std::nullopt;
  const auto digit = [](char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
  };
  std::string out(n, '\0');
  for (std::size_t i = 0; i < n; ++i) {
    const int hi = digit(text[2 * i]), lo = digit(text[2 * i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out[i] = static_cast<char>(hi * 16 + lo);
  }
  return out;
}

std::string sha256(std::string_view bytes) {
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int n = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), md.data(), &n, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("sha256 failed");
  return std::string(reinterpret_cast<const char*>(md.data()), n);
}

// A key or signature file whole, bounded: every way the path can be wrong is a message.
Result<std::string> read_small_file(const std::string& path, const std::string& what,
                                    std::uintmax_t max_bytes) {
  using R = Result<std::string>;
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status))
    return R::failure(what + " " + path + " does not exist", ErrorKind::kNotFound);
  if (std::filesystem::is_directory(status)) return R::failure(what + " " + path + " is a directory");
  // Opening a FIFO blocks until someone writes to it (and a signal does not end the wait).
  if (std::filesystem::is_fifo(status) || std::filesystem::is_socket(status))
    return R::failure(what + " " + path + " is a pipe or socket, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return R::failure("cannot open " + what + " " + path + ": " + std::strerror(errno));
  std::string text;
  char chunk[1 << 14];
  while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
    if (text.size() > max_bytes)
      return R::failure(what + " " + path + " is larger than " + std::to_string(max_bytes) +
                        " bytes, so not a " + what);
  }
  if (in.bad()) return R::failure("error reading " + what + " " + path);
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    return R::failure(what + " " + path + " is empty");
  return text;
}

int no_password(char*, int, int, void*) { return 0; }  // never prompts on a terminal

Pkey private_pkey(std::string_view seed) {
  return Pkey(EVP_PKEY_new_raw_private_key(EVP_PKEY_ED25519, nullptr, bytes_of(seed), seed.size()));
}

std::string pem_of(EVP_PKEY* key, bool private_part) {
  Bio bio(BIO_new(BIO_s_mem()));
  const int ok = private_part ? PEM_write_bio_PrivateKey(bio.get(), key, nullptr, nullptr, 0,
                                                         nullptr, nullptr)
                              : PEM_write_bio_PUBKEY(bio.get(), key);
  if (ok != 1) throw std::runtime_error("PEM encoding failed");
  char* data = nullptr;
  const long n = BIO_get_mem_data(bio.get(), &data);
  return std::string(data, static_cast<std::size_t>(n));
}

bool is_hex_of(std::string_view text, std::size_t n) { return unhex(text, n).has_value(); }

}  // namespace

std::string hex_of(std::string_view bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(bytes.size() * 2);
  for (unsigned char c : bytes) {
    out.push_back(kDigits[c >> 4]);
    out.push_back(kDigits[c & 15]);
  }
  return out;
}

Result<PolicyPublicKey> PolicyPublicKey::from_raw(std::string_view raw) {
  const OpenSslErrorScope errors;
  if (raw.size() != kKeyBytes)
    return Result<PolicyPublicKey>::failure("an Ed25519 public key has 32 bytes, not " +
                                            std::to_string(raw.size()));
  PolicyPublicKey k;
  k.raw_ = std::string(raw);
  k.key_id_ = hex_of(sha256(raw)).substr(0, 16);
  return k;
}

Result<PolicyPublicKey> PolicyPublicKey::read_pem_file(const std::string& path) {
  const OpenSslErrorScope errors;
  using R = Result<PolicyPublicKey>;
  auto text = read_small_file(path, "public key file", kMaxKeyFileBytes);
  if (!text) return text.error_value();
  if (text->find("PRIVATE KEY") != std::string::npos)
    return R::failure("public key file " + path +
                      " holds a private key; a robot gets the public one (`activesense-api "
                      "signing-key show-public`)");
  Bio bio(BIO_new_mem_buf(text->data(), static_cast<int>(text->size())));
  Pkey key(PEM_read_bio_PUBKEY(bio.get(), nullptr, no_password, nullptr));
  if (!key)
    return R::failure("public key file " + path +
                      " is not a PEM public key (-----BEGIN PUBLIC KEY----- ...)");
  if (EVP_PKEY_get_id(key.get()) != EVP_PKEY_ED25519)
    return R::failure("public key file " + path + " holds a key of another algorithm (" +
                      EVP_PKEY_get0_type_name(key.get()) + "), not Ed25519");
  std::string raw(kKeyBytes, '\0');
  std::size_t n = raw.size();
  if (EVP_PKEY_get_raw_public_key(key.get(), reinterpret_cast<unsigned char*>(raw.data()), &n) !=
          1 ||
      n != kKeyBytes)
    return R::failure("public key file " + path + " holds no 32-byte Ed25519 key");
  return from_raw(raw);
}

std::string PolicyPublicKey::pem() const {
  const OpenSslErrorScope errors;
  Pkey key(EVP_PKEY_new_raw_public_key(EVP_PKEY_ED25519, nullptr, bytes_of(raw_), raw_.size()));
  if (!key) throw std::runtime_error("an Ed25519 public key could not be made");
  return pem_of(key.get(), false);
}

PolicySigningKey PolicySigningKey::generate() {
  const OpenSslErrorScope errors;
  std::string seed(kKeyBytes, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(seed.data()), static_cast<int>(seed.size())) != 1)
    throw std::runtime_error("no random bytes for a signing key");
  return from_seed(seed).value();
}

Result<PolicySigningKey> PolicySigningKey::from_seed(std::string_view seed) {
  const OpenSslErrorScope errors;
  using R = Result<PolicySigningKey>;
  if (seed.size() != kKeyBytes)
    return R::failure("an Ed25519 private key has 32 bytes, not " + std::to_string(seed.size()));
  Pkey key = private_pkey(seed);
  if (!key) return R::failure("an Ed25519 private key could not be made");
  std::string raw(kKeyBytes, '\0');
  std::size_t n = raw.size();
  if (EVP_PKEY_get_raw_public_key(key.get(), reinterpret_cast<unsigned char*>(raw.data()), &n) != 1)
    return R::failure("the Ed25519 public key could not be derived");
  PolicySigningKey k;
  k.seed_ = std::string(seed);
  k.public_ = PolicyPublicKey::from_raw(raw).value();
  return k;
}

Result<PolicySigningKey> PolicySigningKey::read_pem_file(const std::string& path) {
  const OpenSslErrorScope errors;
  using R = Result<PolicySigningKey>;
  auto text = read_small_file(path, "signing key file", kMaxKeyFileBytes);
  if (!text) return text.error_value();
  if (text->find("BEGIN PUBLIC KEY") != std::string::npos)
    return R::failure("signing key file " + path +
                      " holds a public key; signing needs the private one");
  Bio bio(BIO_new_mem_buf(text->data(), static_cast<int>(text->size())));
  Pkey key(PEM_read_bio_PrivateKey(bio.get(), nullptr, no_password, nullptr));
  if (!key)
    return R::failure("signing key file " + path +
                      " is not an unencrypted PEM private key (-----BEGIN PRIVATE KEY----- ...)");
  if (EVP_PKEY_get_id(key.get()) != EVP_PKEY_ED25519)
    return R::failure("signing key file " + path + " holds a key of another algorithm (" +
                      EVP_PKEY_get0_type_name(key.get()) + "), not Ed25519");
  std::string seed(kKeyBytes, '\0');
  std::size_t n = seed.size();
  if (EVP_PKEY_get_raw_private_key(key.get(), reinterpret_cast<unsigned char*>(seed.data()), &n) !=
          1 ||
      n != kKeyBytes)
    return R::failure("signing key file " + path + " holds no 32-byte Ed25519 key");
  return from_seed(seed);
}

Result<PolicySigningKey> PolicySigningKey::load_or_make(const std::string& path) {
  using R = Result<PolicySigningKey>;
  std::error_code ec;
  if (std::filesystem::symlink_status(path, ec).type() != std::filesystem::file_type::not_found)
    return read_pem_file(path);
  PolicySigningKey key = generate();
  const std::string text = key.pem();
  // O_EXCL: two processes making the key at once must not both win; the loser reads the winner's.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) {
    if (errno == EEXIST) return read_pem_file(path);
    return R::failure("cannot create signing key file " + path + ": " + std::strerror(errno),
                      ErrorKind::kUnavailable);
  }
  const bool written = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
                       ::fsync(fd) == 0;
  ::close(fd);
  if (!written) {
    ::unlink(path.c_str());
    return R::failure("cannot write signing key file " + path + ": " + std::strerror(errno),
                      ErrorKind::kUnavailable);
  }
  return key;
}

std::string PolicySigningKey::pem() const {
  const OpenSslErrorScope errors;
  return pem_of(private_pkey(seed_).get(), true);
}

std::string PolicySigningKey::signature_line(std::string_view policy_bytes) const {
  const OpenSslErrorScope errors;
  Pkey key = private_pkey(seed_);
  MdCtx ctx(EVP_MD_CTX_new());
  std::string sig(kSignatureBytes, '\0');
  std::size_t n = sig.size();
  if (!key || !ctx || EVP_DigestSignInit(ctx.get(), nullptr, nullptr, nullptr, key.get()) != 1 ||
      EVP_DigestSign(ctx.get(), reinterpret_cast<unsigned char*>(sig.data()), &n,
                     bytes_of(policy_bytes), policy_bytes.size()) != 1 ||
      n != kSignatureBytes)
    throw std::runtime_error("Ed25519 signing failed");
  return std::string(kSignatureTag) + " " + std::to_string(kSignatureFormatVersion) + " ed25519 " +
         public_.key_id() + " " + hex_of(sha256(policy_bytes)) + " " + hex_of(sig);
}

namespace {

struct SignatureLine {
  std::string key_id, sha256_hex, signature;
};

Result<SignatureLine> parse_signature_line(std::string_view line, const std::string& where) {
  using R = Result<SignatureLine>;
  const auto first = line.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return R::failure(where + "the signature is empty");
  line = line.substr(first, line.find_last_not_of(" \t\r\n") - first + 1);
  std::vector<std::string_view> fields;
  for (std::size_t i = 0; i <= line.size() && fields.size() <= 6;) {
    const auto j = std::min(line.find(' ', i), line.size());
    fields.push_back(line.substr(i, j - i));
    i = j + 1;
  }
  const std::string expected = " (expected one line 'activesense-policy-signature 1 ed25519 "
                               "KEY_ID SHA256 SIGNATURE')";
  if (fields.size() != 6 || fields[0] != kSignatureTag)
    return R::failure(where + "not an activesense policy signature" + expected);
  if (fields[1] != std::to_string(kSignatureFormatVersion))
    return R::failure(where + "signature format " + std::string(fields[1].substr(0, 16)) +
                      " is not supported (expected 1)");
  if (fields[2] != "ed25519")
    return R::failure(where + "signature algorithm " + std::string(fields[2].substr(0, 16)) +
                      " is not supported (expected ed25519)");
  if (!is_hex_of(fields[3], 8))
    return R::failure(where + "the signature's key id is not 16 lower-case hex digits");
  if (!is_hex_of(fields[4], 32))
    return R::failure(where + "the signature's sha256 is not 64 lower-case hex digits");
  auto sig = unhex(fields[5], kSignatureBytes);
  if (!sig) return R::failure(where + "the signature is not 128 lower-case hex digits");
  return SignatureLine{std::string(fields[3]), std::string(fields[4]), std::move(*sig)};
}

// kConflict: the line names other bytes (a pair caught between its renames reads again).
Result<PolicyFile> verify_line(std::string_view bytes, const SignatureLine& s,
                               const PolicyPublicKey& key, const std::string& where) {
  using R = Result<PolicyFile>;
  const std::string actual = hex_of(sha256(bytes));
  if (s.sha256_hex != actual)
    return R::failure(where + "the signature is of other bytes (sha256 " +
                          s.sha256_hex.substr(0, 16) + "..., the policy's is " +
                          actual.substr(0, 16) + "...)",
                      ErrorKind::kConflict);
  if (s.key_id != key.key_id())
    return R::failure(where + "signed by key " + s.key_id + ", not by the configured key " +
                      key.key_id());
  Pkey pkey(
      EVP_PKEY_new_raw_public_key(EVP_PKEY_ED25519, nullptr, bytes_of(key.raw()), key.raw().size()));
  MdCtx ctx(EVP_MD_CTX_new());
  if (!pkey || !ctx || EVP_DigestVerifyInit(ctx.get(), nullptr, nullptr, nullptr, pkey.get()) != 1)
    return R::failure("Ed25519 verification could not start", ErrorKind::kInternal);
  if (EVP_DigestVerify(ctx.get(), bytes_of(s.signature), s.signature.size(), bytes_of(bytes),
                       bytes.size()) != 1)
    return R::failure(where + "the signature does not verify against key " + key.key_id() +
                      ": the policy was not signed by it, or was changed since");
  nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
  if (j.is_discarded()) return R::failure(where + "the signed bytes are not JSON");
  auto policy = policy_from_json(j);
  if (!policy) return policy.error_value(where);
  return policy;
}

}  // namespace

Result<PolicyFile> verify_signed_policy(std::string_view policy_bytes,
                                        std::string_view signature_line, const PolicyPublicKey& key,
                                        const std::string& where) {
  const OpenSslErrorScope errors;
  const std::string prefix = where.empty() ? "" : where + ": ";
  auto line = parse_signature_line(signature_line, prefix);
  if (!line) return line.error_value();
  auto r = verify_line(policy_bytes, line.value(), key, prefix);
  if (!r) return r.error_value();
  return r;
}

Result<PolicyFile> read_signed_policy_file(const std::string& path, const PolicyPublicKey& key) {
  auto r = read_signed_policy_bytes(path, key);
  if (!r) return r.error_value();
  return std::move(r->policy);
}

Result<SignedPolicyBytes> read_signed_policy_bytes(const std::string& path,
                                                   const PolicyPublicKey& key) {
  using R = Result<SignedPolicyBytes>;
  const OpenSslErrorScope errors;
  const std::string sig_path = signature_path(path);
  for (int attempt = 0;; ++attempt) {
    // The signature first: a writer renames FILE, then FILE.sig, so a signature read before the
    // file belongs to the file read after it unless a rename fell in between (kConflict).
    auto sig = read_small_file(sig_path, "signature file", kMaxSignatureFileBytes);
    if (!sig) {
      if (sig.kind() == ErrorKind::kNotFound)
        return R::failure("policy file " + path + " has no signature (" + sig_path +
                              " does not exist); a robot acts only on signed policies",
                          ErrorKind::kInvalidArgument);
      return sig.error_value();
    }
    auto line = parse_signature_line(sig.value(), sig_path + ": ");
    if (!line) return line.error_value();
    auto bytes = read_small_file(path, "policy file", kMaxJsonFileBytes);
    if (!bytes) return bytes.error_value();
    auto r = verify_line(bytes.value(), line.value(), key, path + ": ");
    if (r) return SignedPolicyBytes{std::move(r.value()), std::move(bytes.value())};
    if (r.kind() != ErrorKind::kConflict) return r.error_value();
    if (attempt == 4)
      return R::failure(r.error() + "; " + sig_path +
                        " does not belong to this file (replaced without its signature?)");
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
}

}  // namespace activesense
