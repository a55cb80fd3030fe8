// HTTPS through real TLS sockets, with certificates the test makes with the openssl CLI (a CA of
// its own, a server certificate for 127.0.0.1, another CA): activesense-api --tls-cert/--tls-key
// serves the CLI's submit, list and `policy pull` end to end (a learner and a worker on loopback
// DDS, domain 103), and the pulled policy verifies and acts; the server's certificate is verified
// (no --ca-cert, another CA's, a certificate for another name: refused with a message saying how
// to trust it); plain HTTP to the
// TLS port and TLS to a plain port (domain 104) end with a clear error, not a hang; bad certificate
// and key files stop the API at start (exit 2) naming the file, as does an expired certificate
// (one not valid yet starts with a warning).
#include "policy/robot_harness.hpp"

namespace activesense::robot_test {
namespace {

struct CliRun {
  int code = -1;
  std::string out, err;
};

CliRun cli(const fs::path& dir, const std::string& args) {
  const fs::path out = dir / "cli.out", err = dir / "cli.err";
  CliRun r;
  r.code = shell(quoted(ACTIVESENSE_CLI) + " " + args + " < /dev/null > " + quoted(out.string()) +
                 " 2> " + quoted(err.string()));
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

// A CA, a server certificate it signs (for 127.0.0.1 and localhost), and a second CA.
struct Certificates {
  fs::path dir, ca, server_cert, server_key, other_ca;
  bool made = false;
  explicit Certificates(const fs::path& d)
      : dir(d),
        ca(d / "ca.pem"),
        server_cert(d / "server.pem"),
        server_key(d / "server.key"),
        other_ca(d / "other-ca.pem") {
    const std::string q = quoted(dir.string());
    const std::string ec = " -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes ";
    made = shell("cd " + q + " && openssl req -x509" + ec +
                 "-keyout ca.key -out ca.pem -days 2 -subj /CN=activesense-test-ca 2>/dev/null && "
                 "openssl req -x509" + ec +
                 "-keyout other-ca.key -out other-ca.pem -days 2 -subj /CN=other-ca 2>/dev/null && "
                 "openssl req" + ec +
                 "-keyout server.key -out server.csr -subj /CN=localhost 2>/dev/null && "
                 "printf 'subjectAltName=IP:127.0.0.1,DNS:localhost\\n' > ext && "
                 "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial "
                 "-out server.pem -days 2 -extfile ext 2>/dev/null") == 0;
  }
};

// A server certificate for 127.0.0.1 from the CA of `certs` with the validity period given
// (openssl's YYYYMMDDHHMMSSZ), made with `openssl ca`, the one openssl command that takes
// explicit dates; its key is certs.server_key. "" when openssl failed.
std::string certificate_valid(const Certificates& certs, const std::string& name,
                              const std::string& start, const std::string& end) {
  const fs::path d = certs.dir / ("ca-" + name);
  fs::create_directories(d);
  std::ofstream(d / "ca.cnf") << "[ca]\ndefault_ca = d\n[d]\ndatabase = index.txt\n"
                                 "serial = serial\nnew_certs_dir = .\ndefault_md = sha256\n"
                                 "policy = p\n[p]\ncommonName = supplied\n";
  std::ofstream(d / "index.txt") << "";
  std::ofstream(d / "serial") << "01\n";
  const std::string q = quoted(certs.dir.string());
  const std::string out = (d / "server.pem").string();
  const int code =
      shell("cd " + quoted(d.string()) + " && openssl ca -batch -notext -config ca.cnf -cert " + q +
            "/ca.pem" + " -keyfile " + q + "/ca.key -in " + q + "/server.csr -extfile " + q +
            "/ext -startdate " + start + " -enddate " + end + " -out server.pem" + " > log 2>&1");
  return code == 0 ? out : "";
}

int count_lines_with(const std::string& text, const std::string& word) {
  int n = 0;
  for (const auto& line : lines_of(text)) n += line.find(word) != std::string::npos;
  return n;
}

TEST(Tls, SubmitListAndPolicyPullOverHttpsAndTheServerIsVerified) {
  const fs::path dir = fresh_dir("tls");
  const Certificates certs(dir);
  ASSERT_TRUE(certs.made) << "openssl could not make the test certificates";
  ApiProcess api(dir,
                 {"--domain", "103", "--tls-cert", certs.server_cert.string(), "--tls-key",
                  certs.server_key.string()},
                 "api", /*probe=*/false);
  ASSERT_TRUE(api.up()) << api.process().log();
  EXPECT_NE(api.process().log().find("policies are signed with key"), std::string::npos);
  const std::string url = "https://127.0.0.1:" + std::to_string(api.port());
  const std::string base = " --api " + url + " --token " + api.token();
  const std::string ca = " --ca-cert " + quoted(certs.ca.string());

  // Submit and list through the CLI over HTTPS.
  std::ofstream(dir / "config.json") << run_config(2).dump();
  const CliRun submitted = cli(dir, "submit " + quoted((dir / "config.json").string()) + base + ca);
  ASSERT_EQ(submitted.code, 0) << submitted.err;
  const std::string id = lines_of(submitted.out).at(0);
  ASSERT_EQ(id.rfind("exp-", 0), 0u) << submitted.out;
  const CliRun listed = cli(dir, "list" + base + ca);
  ASSERT_EQ(listed.code, 0) << listed.err;
  EXPECT_EQ(count_lines_with(listed.out, id), 1) << listed.out;

  // The server is verified: without the CA, and with another CA, nothing is answered.
  for (const std::string& trust : {std::string(), " --ca-cert " + quoted(certs.other_ca.string())}) {
    const CliRun refused = cli(dir, "list" + base + trust);
    EXPECT_EQ(refused.code, 1) << trust;
    EXPECT_NE(refused.err.find("presented a certificate that does not verify"), std::string::npos)
        << refused.err;
    EXPECT_NE(refused.err.find("--ca-cert"), std::string::npos) << refused.err;
    EXPECT_EQ(refused.out, "");
  }
  // Plain HTTP to the TLS port: an error that says what to do, not a hang.
  const CliRun plain = cli(dir, "list --api http://127.0.0.1:" + std::to_string(api.port()) +
                                    " --token " + api.token());
  EXPECT_EQ(plain.code, 1);
  EXPECT_NE(plain.err.find("use https://"), std::string::npos) << plain.err;

  // The experiment runs; its policy is pulled over HTTPS, verified, and acted on.
  ChildProcess learner(ACTIVESENSE_LEARNER,
                       {"--domain", "103", "--id", "learner", "--state-dir",
                        (dir / "state-learner").string(), "--solver-threads", "1"},
                       (dir / "learner.log").string());
  ChildProcess worker(ACTIVESENSE_WORKER, {"--domain", "103", "--id", "w1"},
                      (dir / "worker.log").string());
  ASSERT_TRUE(eventually([&] {
    const CliRun s = cli(dir, "status " + id + base + ca);
    return s.code == 0 && s.out.find("SUCCEEDED") != std::string::npos;
  })) << cli(dir, "status " + id + base + ca).out
      << learner.log() << worker.log();
  const std::string public_key = (dir / "policy-signing.pub").string();
  ASSERT_EQ(shell(quoted(ACTIVESENSE_API) + " signing-key show-public --db " +
                  quoted(api.db_path()) + " > " + quoted(public_key) + " 2>/dev/null"),
            0);
  const fs::path policy = dir / "robot" / "policy.json";
  fs::create_directories(policy.parent_path());
  const CliRun pulled = cli(dir, "policy pull --experiment " + id + " -o " +
                                     quoted(policy.string()) + " --public-key " +
                                     quoted(public_key) + base + ca);
  ASSERT_EQ(pulled.code, 0) << pulled.err;
  auto file = read_signed_policy_file(policy.string(),
                                      PolicyPublicKey::read_pem_file(public_key).value());
  ASSERT_TRUE(file) << file.error();
  EXPECT_EQ(file->experiment, id);
  EXPECT_EQ(file->policy_version, 2);
  // Pulled again: the same file, a 304 over HTTPS.
  const CliRun again = cli(dir, "policy pull --experiment " + id + " -o " +
                                    quoted(policy.string()) + " --public-key " +
                                    quoted(public_key) + base + ca);
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.err.find("304 Not Modified"), std::string::npos) << again.err;
  // A FILE.sig damaged since (its signature's last digit changed): FILE is not offered as current
  // (no If-None-Match), and the pair is fetched over HTTPS and written again.
  std::string sig = read_text(policy.string() + ".sig");
  ASSERT_GT(sig.size(), 2u);
  const std::size_t last = sig.find_last_not_of("\n");
  sig[last] = sig[last] == '0' ? '1' : '0';
  std::ofstream(policy.string() + ".sig", std::ios::trunc) << sig;
  const CliRun mended =
      cli(dir, "policy pull --experiment " + id + " -o " + quoted(policy.string()) +
                   " --public-key " + quoted(public_key) + base + ca);
  EXPECT_EQ(mended.code, 0) << mended.err;
  EXPECT_NE(mended.err.find("wrote " + policy.string()), std::string::npos) << mended.err;
  EXPECT_TRUE(
      read_signed_policy_file(policy.string(), PolicyPublicKey::read_pem_file(public_key).value()));
  const CliRun acted = cli(dir, "policy act --policy " + quoted(policy.string()) +
                                    " --public-key " + quoted(public_key) +
                                    " --state /dev/null");
  // (An empty --state file is refused: what matters is that the signature passed first.)
  EXPECT_EQ(acted.code, 2);
  EXPECT_NE(acted.err.find("state file"), std::string::npos) << acted.err;
  EXPECT_EQ(acted.err.find("signature"), std::string::npos) << acted.err;
}

TEST(Tls, TlsToAPlainPortIsAClearError) {
  const fs::path dir = fresh_dir("tls-plain");
  const Certificates certs(dir);
  ASSERT_TRUE(certs.made);
  ApiProcess api(dir, {"--domain", "104"});
  ASSERT_TRUE(api.up()) << api.process().log();
  const CliRun r = cli(dir, "list --api https://127.0.0.1:" + std::to_string(api.port()) +
                                " --token " + api.token() + " --ca-cert " +
                                quoted(certs.ca.string()));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no TLS connection"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("use http://"), std::string::npos) << r.err;
  // The server's name is verified too: the certificate is for 127.0.0.1 and localhost, so the
  // same certificate served at 127.0.0.2 (also loopback) is refused although its CA is trusted.
  fs::create_directories(dir / "elsewhere");
  ApiProcess elsewhere(dir / "elsewhere",
                       {"--domain", "104", "--listen", "127.0.0.2:0", "--tls-cert",
                        certs.server_cert.string(), "--tls-key", certs.server_key.string()},
                       "elsewhere", /*probe=*/false);
  ASSERT_TRUE(elsewhere.up()) << elsewhere.process().log();
  const CliRun wrong_name =
      cli(dir, "list --api https://127.0.0.2:" + std::to_string(elsewhere.port()) + " --token " +
                   elsewhere.token() + " --ca-cert " + quoted(certs.ca.string()));
  EXPECT_EQ(wrong_name.code, 1);
  // The chain verified: the message names the host, and does not send the user to --ca-cert.
  EXPECT_NE(wrong_name.err.find("is not for host 127.0.0.2"), std::string::npos) << wrong_name.err;
  EXPECT_EQ(wrong_name.err.find("needs --ca-cert"), std::string::npos) << wrong_name.err;
  // --ca-cert with a plain URL is a usage error, before any request.
  const CliRun usage = cli(dir, "list --api http://127.0.0.1:" + std::to_string(api.port()) +
                                    " --ca-cert " + quoted(certs.ca.string()));
  EXPECT_EQ(usage.code, 2);
  EXPECT_NE(usage.err.find("is for an https:// API"), std::string::npos) << usage.err;
}

TEST(Tls, BadCertificateAndKeyFilesStopTheApiAtStart) {
  const fs::path dir = fresh_dir("tls-bad");
  const Certificates certs(dir);
  ASSERT_TRUE(certs.made);
  std::ofstream(dir / "garbage.pem") << "-----BEGIN CERTIFICATE-----\nnot base64\n";
  std::ofstream(dir / "empty.pem") << "";
  const std::string cert = quoted(certs.server_cert.string()), key = quoted(certs.server_key.string());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--tls-cert " + cert, "--tls-cert and --tls-key go together"},
      {"--tls-key " + key, "--tls-cert and --tls-key go together"},
      {"--tls-cert " + quoted((dir / "none.pem").string()) + " --tls-key " + key, "is not a file"},
      {"--tls-cert " + cert + " --tls-key " + quoted(dir.string()), "is not a file"},
      {"--tls-cert " + key + " --tls-key " + key, "holds no PEM certificate"},
      {"--tls-cert " + quoted((dir / "garbage.pem").string()) + " --tls-key " + key,
       "holds no PEM certificate"},
      {"--tls-cert " + quoted((dir / "empty.pem").string()) + " --tls-key " + key,
       "holds no PEM certificate"},
      {"--tls-cert " + cert + " --tls-key " + cert, "holds no unencrypted PEM private key"},
      // The CA's key with the server's certificate: a pair that does not belong together.
      {"--tls-cert " + cert + " --tls-key " + quoted((dir / "ca.key").string()),
       "is not the key of the certificate"},
  };
  for (const auto& [args, words] : cases) {
    const std::string err = (dir / "api.err").string();
    const int code = shell(quoted(ACTIVESENSE_API) + " --db " +
                           quoted((dir / "never.sqlite").string()) + " --domain 104 " + args +
                           " > /dev/null 2> " + quoted(err));
    EXPECT_EQ(code, 2) << args;
    EXPECT_NE(read_text(err).find(words), std::string::npos) << args << ": " << read_text(err);
  }
  EXPECT_FALSE(fs::exists(dir / "never.sqlite"));
}

TEST(Tls, AnExpiredCertificateIsRefusedAndOneNotValidYetIsServedWithAWarning) {
  const fs::path dir = fresh_dir("tls-dates");
  const Certificates certs(dir);
  ASSERT_TRUE(certs.made);
  const std::string expired =
      certificate_valid(certs, "expired", "20200101000000Z", "20200102000000Z");
  const std::string future =
      certificate_valid(certs, "future", "20990101000000Z", "20990102000000Z");
  ASSERT_FALSE(expired.empty()) << read_text(dir / "ca-expired" / "log");
  ASSERT_FALSE(future.empty()) << read_text(dir / "ca-future" / "log");
  const std::string key = " --tls-key " + quoted(certs.server_key.string());

  // Expired: exit 2 before anything is created, with the dates.
  const std::string err = (dir / "expired.err").string();
  const int code =
      shell(quoted(ACTIVESENSE_API) + " --db " + quoted((dir / "never.sqlite").string()) +
            " --domain 104 --tls-cert " + quoted(expired) + key + " > /dev/null 2> " + quoted(err));
  EXPECT_EQ(code, 2);
  EXPECT_NE(read_text(err).find("expired at 2020-01-02T00:00:00Z (valid from "
                                "2020-01-01T00:00:00Z)"),
            std::string::npos)
      << read_text(err);
  EXPECT_FALSE(fs::exists(dir / "never.sqlite"));

  // Not valid yet: served, with a warning at start; the CLI refuses it, saying why.
  ApiProcess api(dir,
                 {"--domain", "104", "--tls-cert", future, "--tls-key", certs.server_key.string()},
                 "api", /*probe=*/false);
  ASSERT_TRUE(api.up()) << api.process().log();
  EXPECT_NE(api.process().log().find("warning: --tls-cert " + future +
                                     " is not valid before 2099-01-01T00:00:00Z"),
            std::string::npos)
      << api.process().log();
  const CliRun r =
      cli(dir, "list --api https://127.0.0.1:" + std::to_string(api.port()) + " --token " +
                   api.token() + " --ca-cert " + quoted(certs.ca.string()));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("certificate is not yet valid"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace activesense::robot_test
