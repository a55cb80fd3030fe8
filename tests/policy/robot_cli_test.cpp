// `activesense policy act` and `policy pull` as processes. act: a state file and JSON lines on
// standard input, and every bad input (malformed JSON, NaN, 1e999, missing and unknown fields, an
// opponent policy's state without the opponent fields, a huge line, a bad policy file) refused
// naming the problem, exit 2; on standard input a bad line is an error line and the loop goes on.
// pull against a running service: a reader looping on the file while it is replaced never sees a
// partial file; the file's signature FILE.sig is the API's and verifies, a damaged one is fetched
// again; 304 while the experiment is stalled (its only worker killed), a new file when new
// versions appear (a worker started again), a restarted pull costs a 304; bad flags (hostile ids,
// --every 0/nan/-1, an unwritable -o) exit 2 naming the problem.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>

#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"
#include "policy/state_json.hpp"
#include "robot_harness.hpp"

namespace activesense::robot_test {
namespace {

struct CliRun {
  int code = -1;
  std::string out, err;
};

// The CLI with `args` (already quoted where needed) and optional standard input from a file.
CliRun cli(const fs::path& dir, const std::string& args, const std::string& stdin_path = "") {
  const fs::path out = dir / "cli.out", err = dir / "cli.err";
  CliRun r;
  r.code = shell(quoted(ACTIVESENSE_CLI) + " " + args +
                 (stdin_path.empty() ? " < /dev/null" : " < " + quoted(stdin_path)) + " > " +
                 quoted(out.string()) + " 2> " + quoted(err.string()));
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

AugmentedState a_state(double d_cm) {
  AugmentedState s;
  s.ball_distance_cm = d_cm;
  s.ball_bearing_rad = -0.4;
  s.goal_bearing_rad = 0.3;
  s.robot_entropy = 3.0;
  s.ball_entropy = 7.0;
  s.goal_bearing_entropy = 1.2;
  s.pan_rad = 0.1;
  for (int a = 0; a < kSensingActionCount; ++a) s.target_pan_rad[a] = -1.2 + 0.3 * a;
  return s;
}

// A policy file with weights that make every action's Q differ.
fs::path write_policy(const fs::path& dir, bool opponent) {
  PolicyFile f;
  f.experiment = "exp-robot";
  f.policy_version = 1;
  f.policy.basis.opponent = opponent;
  for (int i = 0; i < f.policy.basis.size(); ++i)
    f.policy.weights.push_back(std::sin(0.37 * i) * (1 + i % 7));
  const fs::path path = dir / (opponent ? "opponent-policy.json" : "policy.json");
  EXPECT_TRUE(write_policy_file(path.string(), f));
  return path;
}

fs::path write_file(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

TEST(PolicyAct, AStateFileAndStandardInputGiveTheSameDecision) {
  const fs::path dir = fresh_dir("robot-act");
  const fs::path policy = write_policy(dir, false);
  const std::string state = state_to_json(a_state(42.0)).dump();
  const fs::path state_file = write_file(dir / "state.json", state);
  const CliRun one = cli(dir, "policy act --allow-unsigned --policy " + quoted(policy.string()) + " --state " +
                                  quoted(state_file.string()));
  ASSERT_EQ(one.code, 0) << one.err;
  const Json answer = Json::parse(one.out);
  auto file = read_policy_file(policy.string());
  ASSERT_TRUE(file);
  const auto q = file->policy.basis.q_values(a_state(42.0), file->policy.weights.data());
  ASSERT_EQ(answer["q"].size(), 9u);
  for (int a = 0; a < 9; ++a) EXPECT_EQ(answer["q"][a].get<double>(), q[a]);
  EXPECT_EQ(
      answer["action"],
      std::string(name_of(greedy_action(file->policy.basis, file->policy.weights, a_state(42.0)))));
  const fs::path lines =
      write_file(dir / "states.jsonl", state + "\n" + state_to_json(a_state(70.0)).dump() + "\n");
  const CliRun many = cli(dir, "policy act --allow-unsigned --policy " + quoted(policy.string()), lines.string());
  ASSERT_EQ(many.code, 0) << many.err;
  const auto out = lines_of(many.out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0] + "\n", one.out);
  EXPECT_NE(out[1], out[0]);
}

// By default act uses a policy only when FILE.sig verifies against the public key (--public-key
// or $ACTIVESENSE_PUBLIC_KEY); it then decides exactly as on the same file with --allow-unsigned.
// Every other pair is refused, exit 2, naming what is wrong; without a key it refuses too.
TEST(PolicyAct, ActsOnlyOnAFileWhoseSignatureVerifies) {
  ::unsetenv("ACTIVESENSE_PUBLIC_KEY");
  const fs::path dir = fresh_dir("robot-act-signed");
  const fs::path policy = write_policy(dir, false);
  const PolicySigningKey key = PolicySigningKey::from_seed(std::string(32, 's')).value();
  const PolicySigningKey other = PolicySigningKey::from_seed(std::string(32, 'o')).value();
  const std::string bytes = read_text(policy);
  write_file(policy.string() + ".sig", key.signature_line(bytes) + "\n");
  const fs::path pub = write_file(dir / "public.pem", key.public_key().pem());
  const fs::path priv = write_file(dir / "signing.key", key.pem());
  const fs::path state_file = write_file(dir / "state.json", state_to_json(a_state(42.0)).dump());
  const std::string act = "policy act --state " + quoted(state_file.string()) + " --policy ";

  const CliRun plain = cli(dir, "policy act --allow-unsigned --state " +
                                    quoted(state_file.string()) + " --policy " +
                                    quoted(policy.string()));
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_NE(plain.err.find("without a signature check (--allow-unsigned)"), std::string::npos)
      << plain.err;
  const CliRun good = cli(dir, act + quoted(policy.string()) + " --public-key " + quoted(pub.string()));
  ASSERT_EQ(good.code, 0) << good.err;
  EXPECT_EQ(good.out, plain.out);
  EXPECT_EQ(good.err, "");
  ::setenv("ACTIVESENSE_PUBLIC_KEY", pub.c_str(), 1);
  const CliRun by_env = cli(dir, act + quoted(policy.string()));
  ::unsetenv("ACTIVESENSE_PUBLIC_KEY");
  ASSERT_EQ(by_env.code, 0) << by_env.err;
  EXPECT_EQ(by_env.out, plain.out);

  // The refusals: each a file pair of its own beside the good one.
  const auto pair = [&](const std::string& name, const std::string& body, const std::string& sig) {
    const fs::path p = write_file(dir / name, body);
    if (!sig.empty()) write_file(p.string() + ".sig", sig);
    return quoted(p.string());
  };
  std::string flipped = bytes;
  flipped[bytes.find("\"weights\"") + 20] ^= 1;
  const std::string k = " --public-key " + quoted(pub.string());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {act + quoted(policy.string()), "no public key to verify policies with"},
      {act + pair("nosig.json", bytes, "") + k, "has no signature"},
      {act + pair("flipped.json", flipped, key.signature_line(bytes)) + k,
       "the signature is of other bytes"},
      {act + pair("other.json", bytes, other.signature_line(bytes)) + k,
       "signed by key " + other.public_key().key_id()},
      {act + pair("garbage.json", bytes, "garbage") + k, "not an activesense policy signature"},
      {act + pair("empty.json", bytes, "\n") + k, "is empty"},
      {act + quoted(policy.string()) + " --public-key " + quoted(priv.string()),
       "holds a private key"},
      {act + quoted(policy.string()) + " --public-key " + quoted((dir / "none.pem").string()),
       "does not exist"},
      {act + quoted(policy.string()) + k + " --allow-unsigned", "exclude each other"},
  };
  for (const auto& [args, expect] : cases) {
    const CliRun r = cli(dir, args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(r.out, "") << args;
    EXPECT_NE(r.err.find(expect), std::string::npos) << args << ": " << r.err;
  }
}

// Every bad state, as a --state file (exit 2 naming the problem) and as a line on standard input
// (an error line, the next good line still answered, exit 2 at the end).
TEST(PolicyAct, BadStatesAreRefusedNamingTheProblem) {
  const fs::path dir = fresh_dir("robot-act-bad");
  const fs::path policy = write_policy(dir, false), opponent = write_policy(dir, true);
  Json missing = state_to_json(a_state(42.0));
  missing.erase("ball_entropy");
  Json unknown = state_to_json(a_state(42.0));
  unknown["ball_colour"] = "orange";
  Json short_pans = state_to_json(a_state(42.0));
  short_pans["target_pan_rad"] = {1, 2, 3};
  Json no_opponent = state_to_json(a_state(42.0));
  for (const char* f : {"ball_speed_cm_s", "opponent_distance_cm", "opponent_free_distance_cm"})
    no_opponent.erase(f);
  std::string nan_state = state_to_json(a_state(42.0)).dump();
  nan_state.replace(nan_state.find("42.0"), 4, "NaN");
  std::string inf_state = state_to_json(a_state(42.0)).dump();
  inf_state.replace(inf_state.find("42.0"), 4, "1e999");
  const std::string huge = "{\"ball_distance_cm\": \"" + std::string(200000, 'x') + "\"}";
  struct Case {
    std::string name, text, policy, expect;
  };
  const std::vector<Case> cases = {
      {"malformed", "{\"ball_distance_cm\": 1,", policy.string(), "not valid JSON"},
      {"nan", nan_state, policy.string(), "not valid JSON"},
      {"inf", inf_state, policy.string(), "1e999"},
      {"missing", missing.dump(), policy.string(), "missing \"ball_entropy\""},
      {"unknown", unknown.dump(), policy.string(), "unknown field \"ball_colour\""},
      {"short-pans", short_pans.dump(), policy.string(), "\"target_pan_rad\" must be an array"},
      {"negative", state_to_json(a_state(-5.0)).dump(), policy.string(), "must be >= 0"},
      {"not-an-object", "[1, 2]", policy.string(), "must be a JSON object"},
      {"wrong-scenario", no_opponent.dump(), opponent.string(),
       "missing \"ball_speed_cm_s\": the policy's basis kwok-fox-2004-opponent"},
      {"huge", huge, policy.string(), ""},
  };
  const std::string good = state_to_json(a_state(42.0)).dump();
  for (const Case& c : cases) {
    const fs::path file = write_file(dir / (c.name + ".json"), c.text);
    const CliRun r =
        cli(dir, "policy act --allow-unsigned --policy " + quoted(c.policy) + " --state " + quoted(file.string()));
    EXPECT_EQ(r.code, 2) << c.name << ": " << r.out << r.err;
    EXPECT_NE(r.err.find("activesense policy act: "), std::string::npos) << c.name << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.name << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << c.name << ": " << r.out;
    // On standard input, between two good lines.
    const fs::path lines =
        write_file(dir / (c.name + ".jsonl"), good + "\n" + c.text + "\n" + good);
    const CliRun s = cli(dir, "policy act --allow-unsigned --policy " + quoted(c.policy), lines.string());
    EXPECT_EQ(s.code, 2) << c.name << ": " << s.err;
    const auto out = lines_of(s.out);
    ASSERT_EQ(out.size(), 3u) << c.name << ": " << s.out;
    const Json error = Json::parse(out[1]);
    ASSERT_TRUE(error.contains("error")) << c.name << ": " << out[1];
    const std::string why = error["error"];
    EXPECT_EQ(why.rfind("line 2: ", 0), 0u) << c.name << ": " << why;
    const std::string expect = c.name == "huge" ? "longer than 64 KiB"
                               : c.expect == "" ? "line 2"
                                                : c.expect;
    EXPECT_NE(why.find(expect), std::string::npos) << c.name << ": " << why;
    EXPECT_LT(out[1].size(), 1000u) << c.name;  // a huge line is not echoed back
    if (c.policy == policy.string()) {
      EXPECT_EQ(out[0], out[2]) << c.name;
      EXPECT_TRUE(Json::parse(out[2]).contains("action")) << c.name;
    }
  }
  // An empty line is answered too (every line gets one answer, so a bridge stays in step).
  const fs::path empty = write_file(dir / "empty.jsonl", good + "\n\n" + good + "\n");
  const CliRun e = cli(dir, "policy act --allow-unsigned --policy " + quoted(policy.string()), empty.string());
  EXPECT_EQ(e.code, 2);
  const auto out = lines_of(e.out);
  ASSERT_EQ(out.size(), 3u) << e.out;
  EXPECT_NE(out[1].find("line 2: an empty line"), std::string::npos) << out[1];
}

TEST(PolicyAct, BadFlagsAndPolicyFilesExitTwo) {
  const fs::path dir = fresh_dir("robot-act-flags");
  const fs::path policy = write_policy(dir, false);
  Json truncated = Json::parse(read_text(policy));
  truncated["weights"].erase(truncated["weights"].begin());
  const fs::path short_policy = write_file(dir / "short.json", truncated.dump());
  Json future = Json::parse(read_text(policy));
  future["format_version"] = 99;
  const fs::path future_policy = write_file(dir / "future.json", future.dump());
  const fs::path half = write_file(dir / "half.json", read_text(policy).substr(0, 300));
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"policy act", "--policy FILE is required"},
      {"policy act --allow-unsigned --policy " + quoted((dir / "nope.json").string()), "does not exist"},
      {"policy act --allow-unsigned --policy " + quoted(dir.string()), "is a directory"},
      {"policy act --allow-unsigned --policy " + quoted(half.string()), "is not valid JSON"},
      {"policy act --allow-unsigned --policy " + quoted(short_policy.string()), "weights, basis kwok-fox-2004"},
      {"policy act --allow-unsigned --policy " + quoted(future_policy.string()), "format_version"},
      {"policy act --allow-unsigned --policy " + quoted(policy.string()) + " --state " +
           quoted((dir / "nope.json").string()),
       "does not exist"},
      {"policy act --allow-unsigned --policy " + quoted(policy.string()) + " --policy x", "given twice"},
      {"policy act --allow-unsigned --policy " + quoted(policy.string()) + " --frobnicate", "unknown flag"},
  };
  for (const auto& [args, expect] : cases) {
    const CliRun r = cli(dir, args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find(expect), std::string::npos) << args << ": " << r.err;
  }
}

TEST(PolicyPull, BadFlagsExitTwoBeforeAnyRequest) {
  const fs::path dir = fresh_dir("robot-pull-flags");
  const std::string out = quoted((dir / "p.json").string());
  // Port 1: nothing listens there, so a case that reached a request would exit 1, not 2.
  const std::string api = " --api http://127.0.0.1:1";
  const PolicySigningKey key = PolicySigningKey::from_seed(std::string(32, 'p')).value();
  const fs::path pub = write_file(dir / "public.pem", key.public_key().pem());
  const fs::path priv = write_file(dir / "signing.key", key.pem());
  const fs::path ca = write_file(dir / "ca.pem", "not a certificate");
  ::setenv("ACTIVESENSE_PUBLIC_KEY", pub.c_str(), 1);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"policy pull --experiment exp-1 -o " + out + " --public-key " + quoted(priv.string()),
       "holds a private key"},
      {"policy pull --experiment exp-1 -o " + out + " --public-key " + quoted(dir.string()),
       "is a directory"},
      {"policy pull --experiment exp-1 -o " + out + " --public-key ''", "does not exist"},
      {"policy pull --experiment exp-1 -o " + out + " --ca-cert " + quoted(ca.string()),
       "is for an https:// API"},
      {"policy pull --experiment exp-1 -o " + out + " --ca-cert " + quoted(ca.string()) +
           " --api https://127.0.0.1:1",
       "holds no PEM certificate"},
      {"policy pull -o " + out, "--experiment ID is required"},
      {"policy pull --experiment exp-1", "-o FILE is required"},
      {"policy pull --experiment ../etc -o " + out, "--experiment"},
      {"policy pull --experiment 'a/b' -o " + out, "--experiment"},
      {"policy pull --experiment '' -o " + out, "--experiment"},
      {"policy pull --experiment " + std::string(65, 'a') + " -o " + out, "--experiment"},
      {"policy pull --experiment exp-1 -o " + out + " --every 0", "--every must be a number"},
      {"policy pull --experiment exp-1 -o " + out + " --every nan", "--every must be a number"},
      {"policy pull --experiment exp-1 -o " + out + " --every -1", "--every must be a number"},
      {"policy pull --experiment exp-1 -o " + out + " --every 1e999", "--every must be a number"},
      {"policy pull --experiment exp-1 -o /proc/activesense-policy.json", "cannot be written"},
      {"policy pull --experiment exp-1 -o " + quoted(dir.string()), "is a directory"},
      {"policy pull --experiment exp-1 -o " + quoted((dir / "no" / "p.json").string()),
       "does not exist"},
      {"policy pull --experiment exp-1 -o " + out + " --api ftp://x", "--api"},
  };
  for (const auto& [args, expect] : cases) {
    const CliRun r = cli(dir, args + (args.find("--api") == std::string::npos ? api : ""));
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find("activesense policy pull: "), std::string::npos) << args << r.err;
    EXPECT_NE(r.err.find(expect), std::string::npos) << args << ": " << r.err;
  }
  // Reachable flags but no API: a failure while running (exit 1), and no file appears.
  const CliRun r = cli(dir, "policy pull --experiment exp-1 -o " + out + api);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("cannot connect"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "p.json"));

  // A pull killed mid-write leaves ".p.json.tmp-XXXXXX"; the next pull removes such files once
  // they are a minute old (no write takes that long) and nothing else: not a fresh one (another
  // pull may be writing it), not other names.
  const auto planted = [&](const std::string& name, std::chrono::minutes age) {
    write_file(dir / name, "{partial");
    fs::last_write_time(dir / name, fs::file_time_type::clock::now() - age);
    return dir / name;
  };
  const fs::path stale = planted(".p.json.tmp-Ab12Cd", std::chrono::minutes(90));
  const fs::path fresh = planted(".p.json.tmp-Fr35hX", std::chrono::minutes(0));
  const fs::path longer = planted(".p.json.tmp-Ab12Cd7", std::chrono::minutes(90));
  const fs::path other = planted(".q.json.tmp-Ab12Cd", std::chrono::minutes(90));
  const CliRun tidy = cli(dir, "policy pull --experiment exp-1 -o " + out + api);
  EXPECT_EQ(tidy.code, 1) << tidy.err;
  EXPECT_NE(tidy.err.find("removed 1 temporary file(s)"), std::string::npos) << tidy.err;
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(fresh));
  EXPECT_TRUE(fs::exists(longer));
  EXPECT_TRUE(fs::exists(other));
}

struct FileId {
  ino_t inode = 0;
  bool operator==(const FileId&) const = default;
};
FileId file_id(const fs::path& p) {
  struct stat st {};
  return stat(p.c_str(), &st) == 0 ? FileId{st.st_ino} : FileId{};
}

int count_of(const std::string& text, const std::string& word) {
  int n = 0;
  for (auto at = text.find(word); at != std::string::npos; at = text.find(word, at + 1)) ++n;
  return n;
}

TEST(PolicyPull, KeepsAFileCurrentWith304sAndNeverAPartialFile) {
  Cluster cl("robot-pull", 198);
  ASSERT_TRUE(cl.api->up());
  const int batches = 6;
  const std::string id = submit_ok(*cl.api->client(), Json{{"config", run_config(batches)}});
  ASSERT_FALSE(id.empty());
  const std::string path = "/api/v1/experiments/" + id;
  const fs::path file = cl.dir / "robot" / "policy.json";
  fs::create_directories(file.parent_path());

  // A robot's reader: loops on the file while pull replaces it; every read must be a whole policy.
  std::atomic<bool> done{false};
  std::atomic<long> reads{0}, bad_reads{0}, read_errors{0};
  std::atomic<std::int64_t> last_version{0};
  std::string first_bad;
  // Read with POSIX calls so that a failed read (counted apart) is told from a file whose bytes
  // are not a whole policy (the failure this test is for); a bad read reports the file's size.
  std::thread reader([&] {
    while (!done) {
      const int fd = open(file.c_str(), O_RDONLY);
      if (fd >= 0) {
        struct stat st {};
        const bool sized = fstat(fd, &st) == 0;
        std::string text;
        char chunk[4096];
        ssize_t n = 0;
        while ((n = read(fd, chunk, sizeof chunk)) > 0 || (n < 0 && errno == EINTR))
          if (n > 0) text.append(chunk, static_cast<std::size_t>(n));
        close(fd);
        if (n < 0) {
          ++read_errors;
        } else {
          const Json j = Json::parse(text, nullptr, false);
          auto p = j.is_discarded() ? Result<PolicyFile>::failure("not JSON") : policy_from_json(j);
          ++reads;
          if (!p || p->experiment != id) {
            if (bad_reads++ == 0)
              first_bad = "(" + std::to_string(text.size()) + " bytes read, file size " +
                          (sized ? std::to_string(st.st_size) : "?") + ") " + text.substr(0, 200);
          } else {
            last_version = p->policy_version;
          }
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  ChildProcess pull(ACTIVESENSE_CLI,
                    {"policy", "pull", "--api", cl.url(), "--experiment", id, "-o", file.string(),
                     "--every", "0.1"},
                    (cl.dir / "pull.log").string());
  // No policy yet (no worker): reported, asked again, no file.
  ASSERT_TRUE(eventually([&] { return pull.log().find("has no policy yet") != std::string::npos; }))
      << pull.log();
  EXPECT_FALSE(fs::exists(file));

  cl.worker("w1");
  ASSERT_TRUE(eventually([&] { return last_version >= 1; })) << pull.log() << cl.logs();
  cl.kill("w1");  // the experiment stalls: no new version until a worker comes back
  // A batch whose episodes were all in when the worker died may still be learned: the stall is
  // the stretch over which pull answered 304 five times and the API's versions did not move.
  FileId before;
  bool stalled = false;
  for (int attempt = 0; attempt < 10 && !stalled; ++attempt) {
    const auto versions = cl.get(path + "/policies")["policies"].size();
    ASSERT_TRUE(eventually([&] { return last_version == std::int64_t(versions); })) << pull.log();
    before = file_id(file);
    const int not_modified = count_of(pull.log(), "304 Not Modified");
    ASSERT_TRUE(eventually([&] {
      return count_of(pull.log(), "304 Not Modified") >= not_modified + 5;
    })) << pull.log();
    stalled = cl.get(path + "/policies")["policies"].size() == versions &&
              last_version == std::int64_t(versions);
  }
  ASSERT_TRUE(stalled) << pull.log();
  const std::int64_t stalled_version = last_version;
  ASSERT_NE(cl.get(path)["state"], "SUCCEEDED") << "the experiment ended before its worker died";
  EXPECT_EQ(file_id(file), before) << "a 304 rewrote the file";

  cl.worker("w2");
  ASSERT_TRUE(eventually([&] { return cl.get(path)["state"] == "SUCCEEDED"; }))
      << cl.get(path).dump() << cl.logs();
  ASSERT_TRUE(eventually([&] { return last_version == batches; })) << pull.log();
  // (Not the file's inode: a freed inode number is reused, so after several replacements the
  // file may have the number it had before — seen once in ten runs.)
  const auto now = read_policy_file(file.string());
  ASSERT_TRUE(now) << now.error();
  EXPECT_GT(now->policy_version, stalled_version);
  done = true;
  reader.join();
  // A file damaged or deleted behind pull's back is fetched again, not reported current (a review
  // found pull offering the ETag it last wrote, so a deleted file got 304s for ever).
  {
    auto latest = cl.api->client()->Get((path + "/policies/latest").c_str());
    ASSERT_TRUE(latest);
    { std::ofstream(file, std::ios::trunc) << "{garbage"; }
    EXPECT_TRUE(eventually([&] { return read_text(file) == latest->body; })) << pull.log();
    fs::remove(file);
    EXPECT_TRUE(eventually([&] { return fs::exists(file) && read_text(file) == latest->body; }))
        << pull.log();
    // A signature damaged beside an intact file: the pair no longer verifies, so it is fetched.
    const std::string sig = latest->get_header_value("X-Policy-Signature") + "\n";
    { std::ofstream(file.string() + ".sig", std::ios::trunc) << "garbage\n"; }
    EXPECT_TRUE(eventually([&] { return read_text(file.string() + ".sig") == sig; })) << pull.log();
  }
  pull.terminate();
  pull.wait(10);
  EXPECT_GT(reads, 100);
  EXPECT_EQ(bad_reads, 0) << "first bad read: " << first_bad << " (read errors: " << read_errors
                          << ")";
  const std::string log = pull.log();
  EXPECT_GE(count_of(log, "wrote "), 5) << log;  // new versions, then the three repairs
  EXPECT_NE(log.find("policy version " + std::to_string(batches)), std::string::npos) << log;
  // The file is the API's latest, byte for byte; no temporary file is left next to it.
  auto latest = cl.api->client()->Get((path + "/policies/latest").c_str());
  ASSERT_TRUE(latest);
  EXPECT_EQ(read_text(file), latest->body);
  EXPECT_EQ(std::distance(fs::directory_iterator(file.parent_path()), fs::directory_iterator()), 2);
  // Beside it its signature, the API's, which verifies with the cluster's public key.
  EXPECT_EQ(read_text(file.string() + ".sig"), latest->get_header_value("X-Policy-Signature") + "\n");
  EXPECT_TRUE(read_signed_policy_file(file.string(), cl.public_key()));

  // A pull started again offers the file's own ETag: a 304, the file untouched.
  const FileId final_file = file_id(file);
  const CliRun again = cli(cl.dir, "policy pull --api " + cl.url() + " --experiment " + id +
                                       " -o " + quoted(file.string()));
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.err.find("304 Not Modified, policy version " + std::to_string(batches)),
            std::string::npos)
      << again.err;
  EXPECT_EQ(file_id(file), final_file);
  // An experiment the API does not know: exit 1 with its error, nothing written.
  const CliRun unknown =
      cli(cl.dir, "policy pull --api " + cl.url() + " --experiment exp-000000000000 -o " +
                      quoted((cl.dir / "other.json").string()));
  EXPECT_EQ(unknown.code, 1) << unknown.err;
  EXPECT_NE(unknown.err.find("RESOURCE_DOES_NOT_EXIST"), std::string::npos) << unknown.err;
  EXPECT_FALSE(fs::exists(cl.dir / "other.json"));
}

}  // namespace
}  // namespace activesense::robot_test
