#include "local/filter/feature_deletion.hpp"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <string>

#include "local/sqrt/rank_one_update.hpp"
#include "local/sqrt/upper_factor.hpp"

namespace srslam {

using Eigen::Index;
using Eigen::MatrixXd;
using Code = FeatureStatus::Code;

namespace {

// Entry indices of the ids, last in the state first, so that removing one leaves the offsets
// of those still to be removed valid.
FeatureStatus entries_of(const std::vector<long>& ids, const FilterState& st, Index rows, Index cols,
                         std::vector<size_t>* entries) {
  const Index N = st.layout.state_dim();
  if (st.x.size() != N || rows != N || cols != N)
    return FeatureStatus::failure(Code::bad_input, -1,
                                  "state of size " + std::to_string(st.x.size()) + ", layout " + std::to_string(N) +
                                      ", covariance " + std::to_string(rows) + "x" + std::to_string(cols));
  std::set<long> seen;
  for (size_t q = 0; q < ids.size(); ++q) {
    if (!seen.insert(ids[q]).second)
      return FeatureStatus::failure(Code::bad_input, static_cast<Index>(q), "id " + std::to_string(ids[q]) + " repeated");
    size_t e = 0;
    while (e < st.layout.entries.size() && st.layout.entries[e].id != ids[q]) ++e;
    if (e == st.layout.entries.size())
      return FeatureStatus::failure(Code::bad_input, static_cast<Index>(q), "no entry with id " + std::to_string(ids[q]));
    entries->push_back(e);
  }
  std::sort(entries->rbegin(), entries->rend());
  return FeatureStatus::success();
}

void remove_entry(size_t e, FilterState* st) {
  const MapEntry gone = st->layout.entries[e];
  const Index d = entry_dim(gone.kind), N = st->x.size();
  Eigen::VectorXd x(N - d);
  x.head(gone.offset) = st->x.head(gone.offset);
  x.tail(N - gone.offset - d) = st->x.tail(N - gone.offset - d);
  st->x = std::move(x);
  st->layout.entries.erase(st->layout.entries.begin() + static_cast<std::ptrdiff_t>(e));
  for (size_t i = e; i < st->layout.entries.size(); ++i) st->layout.entries[i].offset -= d;
}

}  // namespace

void marginalise_factor_columns(MatrixXd* S_io, Index offset, Index dim) {
  MatrixXd& S = *S_io;
  const Index n = S.rows();
  if (S.cols() != n || offset < 0 || dim < 0 || offset + dim > n)
    throw std::invalid_argument("marginalise_factor_columns: columns [" + std::to_string(offset) + ", " +
                                std::to_string(offset + dim) + ") outside a " + std::to_string(n) + "x" +
                                std::to_string(S.cols()) + " factor");
  const Index after = n - offset - dim;
  MatrixXd R(n - dim, n - dim);
  R.topLeftCorner(offset, offset) = S.topLeftCorner(offset, offset);
  R.topRightCorner(offset, after) = S.topRightCorner(offset, after);
  R.bottomLeftCorner(after, offset).setZero();
  R.bottomRightCorner(after, after) = S.bottomRightCorner(after, after);
  if (after > 0) {
    // The entry's own rows, without its columns, are square-root directions the later rows
    // must absorb: RᵀR gains v vᵀ for each.
    auto trailing = R.bottomRightCorner(after, after);
    Eigen::VectorXd v(after);
    for (Index r = 0; r < dim; ++r) {
      v = S.row(offset + r).tail(after).transpose();
      update_rank1(trailing, v);
    }
    // A row whose marginal pivot is zero (T_FO copies of r) receives rounding from the
    // rotations; the canonical form moves it into the rows below and zeroes the row.
    canonicalize_upper_factor(trailing);
  }
  S = std::move(R);
}

FeatureStatus delete_features_factor(const std::vector<long>& ids, FilterState* state, MatrixXd* S) {
  std::vector<size_t> entries;
  const FeatureStatus status = entries_of(ids, *state, S->rows(), S->cols(), &entries);
  if (!status.ok) return status;
  for (size_t e : entries) {
    const MapEntry& entry = state->layout.entries[e];
    marginalise_factor_columns(S, entry.offset, entry_dim(entry.kind));
    remove_entry(e, state);
  }
  return status;
}

FeatureStatus delete_features_dense(const std::vector<long>& ids, FilterState* state, MatrixXd* P) {
  std::vector<size_t> entries;
  const FeatureStatus status = entries_of(ids, *state, P->rows(), P->cols(), &entries);
  if (!status.ok) return status;
  std::vector<char> drop(static_cast<size_t>(P->rows()), 0);
  for (size_t e : entries) {
    const MapEntry& entry = state->layout.entries[e];
    for (Index i = 0; i < entry_dim(entry.kind); ++i) drop[static_cast<size_t>(entry.offset + i)] = 1;
  }
  std::vector<Index> keep;
  for (Index i = 0; i < P->rows(); ++i)
    if (!drop[static_cast<size_t>(i)]) keep.push_back(i);
  MatrixXd kept = (*P)(keep, keep);
  *P = std::move(kept);
  for (size_t e : entries) remove_entry(e, state);
  return status;
}

}  // namespace srslam
