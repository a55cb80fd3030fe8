// Reads the gzipped CSVs with zlib; see lstdq_synthetic.hpp for what the problem is.
#include "support/lstdq_synthetic.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace activesense::testing_support {
namespace {

constexpr int kStates = 10000, kBlock = 36, kActions = 9;

template <class F>
bool for_each_line(const std::string& path, F&& f) {
  gzFile g = gzopen(path.c_str(), "rb");
  if (!g) return false;
  char buf[4096];
  bool header = true;
  while (gzgets(g, buf, sizeof buf)) {
    if (header) {
      header = false;
      continue;
    }
    f(buf);
  }
  gzclose(g);
  return true;
}

Result<Eigen::VectorXd> read_column(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Result<Eigen::VectorXd>::failure("cannot open " + path);
  std::string line;
  std::getline(in, line);
  std::vector<double> v;
  while (std::getline(in, line))
    if (!line.empty()) v.push_back(std::strtod(line.c_str(), nullptr));
  return Eigen::VectorXd(
      Eigen::Map<Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
}

}  // namespace

Result<SyntheticLstdq> load_synthetic_lstdq(const std::string& dir) {
  using R = Result<SyntheticLstdq>;
  SyntheticLstdq s;
  s.table = std::make_shared<std::vector<double>>(static_cast<std::size_t>(kStates) * kBlock, 0.0);
  auto& table = *s.table;
  if (!for_each_line(dir + "/features.csv.gz", [&](const char* line) {
        char* end;
        const long st = std::strtol(line, &end, 10);
        const long f = std::strtol(end + 1, &end, 10);
        table[st * kBlock + f] = std::strtod(end + 1, nullptr);
      }))
    return R::failure("cannot read " + dir + "/features.csv.gz");
  // Sparse view of the table, flat (offsets into one index and one value array): the solver
  // calls next_features ten times per sample, and per-state vectors cost a pointer chase each.
  struct SparseTable {
    std::vector<int> offset{0}, index;
    std::vector<double> value;
  };
  auto sparse = std::make_shared<SparseTable>();
  for (int st = 0; st < kStates; ++st) {
    for (int f = 0; f < kBlock; ++f)
      if (table[st * kBlock + f] != 0.0) {
        sparse->index.push_back(f);
        sparse->value.push_back(table[st * kBlock + f]);
      }
    sparse->offset.push_back(static_cast<int>(sparse->index.size()));
  }
  lspi::Problem& p = s.problem;
  p.feature_count = kBlock * kActions;
  p.action_count = kActions;
  if (!for_each_line(dir + "/samples.csv.gz", [&](const char* line) {
        char* end;
        const long st = std::strtol(line, &end, 10);
        const long a = std::strtol(end + 1, &end, 10);
        const double r = std::strtod(end + 1, &end);
        const long next = std::strtol(end + 1, &end, 10);
        const int b = sparse->offset[st], e = sparse->offset[st + 1];
        int shifted[kBlock];
        for (int j = b; j < e; ++j)
          shifted[j - b] = sparse->index[j] + kBlock * static_cast<int>(a);
        p.add(shifted, sparse->value.data() + b, e - b, r, false, next);
      }))
    return R::failure("cannot read " + dir + "/samples.csv.gz");
  int widest = 0;
  for (int st = 0; st < kStates; ++st)
    widest = std::max(widest, sparse->offset[st + 1] - sparse->offset[st]);
  p.max_next_nonzeros = widest;
  p.next_features = [sparse](std::int64_t st, int a, int* idx, double* val) {
    const int b = sparse->offset[st], e = sparse->offset[st + 1];
    const int shift = kBlock * a;
    for (int j = b; j < e; ++j) {
      idx[j - b] = sparse->index[j] + shift;
      val[j - b] = sparse->value[j];
    }
    return e - b;
  };
  auto pw = read_column(dir + "/policy_weights.csv");
  auto rw = read_column(dir + "/reference_weights.csv");
  if (!pw) return R::failure(pw.error());
  if (!rw) return R::failure(rw.error());
  s.policy_weights = pw.value();
  s.reference_weights = rw.value();
  return s;
}

}  // namespace activesense::testing_support
