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
  // Sparse view of each table state: its nonzero features.
  auto nz_index = std::make_shared<std::vector<std::vector<int>>>(kStates);
  auto nz_value = std::make_shared<std::vector<std::vector<double>>>(kStates);
  for (int st = 0; st < kStates; ++st)
    for (int f = 0; f < kBlock; ++f)
      if (table[st * kBlock + f] != 0.0) {
        (*nz_index)[st].push_back(f);
        (*nz_value)[st].push_back(table[st * kBlock + f]);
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
        const auto& idx = (*nz_index)[st];
        int shifted[kBlock];
        for (std::size_t j = 0; j < idx.size(); ++j)
          shifted[j] = idx[j] + kBlock * static_cast<int>(a);
        p.add(shifted, (*nz_value)[st].data(), static_cast<int>(idx.size()), r, false, next);
      }))
    return R::failure("cannot read " + dir + "/samples.csv.gz");
  std::size_t widest = 0;
  for (const auto& i : *nz_index) widest = std::max(widest, i.size());
  p.max_next_nonzeros = static_cast<int>(widest);
  p.next_features = [nz_index, nz_value](std::int64_t st, int a, int* idx, double* val) {
    const auto& i = (*nz_index)[st];
    const auto& v = (*nz_value)[st];
    for (std::size_t j = 0; j < i.size(); ++j) {
      idx[j] = i[j] + kBlock * a;
      val[j] = v[j];
    }
    return static_cast<int>(i.size());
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
