// HTTPS through real TLS sockets, with certificates the test makes with the openssl CLI (a CA of
// its own, a server certificate for 127.0.0.1, another CA): activesense-api --tls-cert/--tls-key
// serves the CLI's submit, list and `policy pull` end to end (a learner and a worker on loopback
// DDS, domain 103), and the pulled policy verifies and acts; the server's certificate is verified
// (no --ca-cert, another CA's, a certificate for another name: refused with a message saying how
// to trust it); plain HTTP to the
// TLS port and TLS to a plain port (domain 104) end with a clear error, not a hang; bad certificate
// and key files stop the API at start (exit 2) naming the file.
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

}  // namespace
}  // namespace activesense::robot_test
