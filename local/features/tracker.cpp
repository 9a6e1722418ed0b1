#include "local/features/tracker.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <set>

#include "common/chi_squared.hpp"

namespace srslam {

namespace {

// Lower rank = preferred reference: the structured SRUKF takes the decisions while it is
// going, then the next filter that is.
int reference_rank(const std::string& name) {
  if (name == "srukf") return 0;
  if (name == "srukf_dense") return 1;
  if (name == "ukf") return 2;
  return 3;
}

}  // namespace

Tracker::Tracker(std::vector<Filter*> filters, const TrackerOptions& options, int image_width, int image_height,
                 std::vector<KnownPoint> known_points)
    : filters_(std::move(filters)),
      options_(options),
      width_(image_width),
      height_(image_height),
      known_(std::move(known_points)),
      manager_(options.map, image_width, image_height),
      gate_(chi_squared_quantile(options.gate_probability, 2.0)) {
  const size_t F = filters_.size();
  order_.resize(F);
  for (size_t f = 0; f < F; ++f) order_[f] = f;
  std::stable_sort(order_.begin(), order_.end(), [&](size_t a, size_t b) {
    return reference_rank(filters_[a]->name()) < reference_rank(filters_[b]->name());
  });
  failed_.assign(F, false);
  failure_what_.assign(F, "");
  recoveries_.assign(F, 0);
}

std::vector<Filter*> Tracker::alive() const {
  std::vector<Filter*> a;
  for (size_t f : order_)
    if (!failed_[f]) a.push_back(filters_[f]);
  return a;
}

void Tracker::fail(size_t f, const std::string& why) {
  if (failed_[f]) return;
  failed_[f] = true;
  failure_what_[f] = "frame " + std::to_string(frame_) + ": " + why;
}

void Tracker::run(const LockstepOperation& op, bool refusable, bool* refused_out) {
  std::vector<size_t> who;
  for (size_t f : order_)
    if (!failed_[f]) who.push_back(f);
  if (who.empty()) return;
  std::vector<Filter*> ptrs;
  for (size_t f : who) ptrs.push_back(filters_[f]);
  LockstepRunner runner(ptrs);
  bool refused = false;
  const std::vector<StepResult> r = refusable ? runner.apply_or_undo(op, &refused) : runner.apply(op);
  realigned_ += runner.realigned_steps();
  if (refused_out) *refused_out = refused;
  if (refused) {
    ++refused_;
    return;
  }
  for (size_t k = 0; k < who.size(); ++k) {
    if (r[k].recovered) ++recoveries_[who[k]];
    if (!r[k].ok) fail(who[k], r[k].what);
  }
}

void Tracker::predict(double dt) {
  run([dt](Filter& f, StepForm form) { return f.predict(dt, form); }, false);
}

PredictedMeasurements Tracker::predict_in_every_filter(const std::vector<MeasurementTarget>& targets) {
  // A target is used only if every filter can predict it: one decision for all, and a
  // follower is never asked to update with a measurement its own estimate cannot project.
  const std::vector<Filter*> who = alive();
  PredictedMeasurements out;
  for (size_t k = 0; k < who.size(); ++k) {
    PredictedMeasurements p = who[k]->predict_measurements(targets);
    if (k == 0) {
      out = std::move(p);
    } else {
      for (size_t t = 0; t < targets.size(); ++t) out.predictable[t] = out.predictable[t] && p.predictable[t];
    }
  }
  return out;
}

const PredictedMeasurements& Tracker::predict_targets(const FrameObservations& seen) {
  const std::vector<Filter*> who = alive();
  predicted_ = PredictedMeasurements();
  target_ids_.clear();
  if (who.empty()) return predicted_;
  const MapLayout& layout = who[0]->state().layout;
  std::vector<MeasurementTarget> targets;
  for (size_t k = 0; k < layout.entries.size(); ++k) {
    MeasurementTarget t;
    t.entry = k;
    targets.push_back(t);
    target_ids_.push_back(layout.entries[k].id);
  }
  feature_targets_ = targets.size();
  for (const KnownPoint& p : known_)
    if (seen.count(p.id)) {
      MeasurementTarget t;
      t.kind = MeasurementTarget::Kind::known_point;
      t.known_point = p.position;
      targets.push_back(t);
      target_ids_.push_back(p.id);
    }
  predicted_ = predict_in_every_filter(targets);
  // A negative id is a state entry that is not a feature (the submap builder's copy of its
  // start velocity, local/submap/submap_builder.hpp): it stays in the state but is never searched for,
  // measured or counted as an attempt.
  for (size_t t = 0; t < feature_targets_; ++t)
    if (target_ids_[t] < 0) predicted_.predictable[t] = false;
  predicted_pixels_.assign(feature_targets_, Eigen::Vector2d::Constant(std::nan("")));
  for (size_t t = 0; t < feature_targets_; ++t)
    if (predicted_.predictable[t]) predicted_pixels_[t] = predicted_.mean.segment<2>(2 * static_cast<Eigen::Index>(t));
  return predicted_;
}

TrackerFrameReport Tracker::update(long frame, const FrameObservations& seen, const std::vector<long>* searched) {
  frame_ = frame;
  TrackerFrameReport rep;
  const auto in_image = [&](const Eigen::Vector2d& p) {
    return p.allFinite() && p.x() >= 0 && p.y() >= 0 && p.x() <= width_ - 1 && p.y() <= height_ - 1;
  };
  const std::set<long> looked_for = searched ? std::set<long>(searched->begin(), searched->end()) : std::set<long>();
  std::vector<size_t> chosen;
  std::vector<Eigen::Vector2d> z_chosen;
  for (size_t t = 0; t < target_ids_.size(); ++t) {
    if (!predicted_.predictable[t]) continue;
    const Eigen::Vector2d h = predicted_.mean.segment<2>(2 * static_cast<Eigen::Index>(t));
    const bool is_feature = t < feature_targets_;
    if (!in_image(h)) continue;
    if (is_feature && (!searched || looked_for.count(target_ids_[t]))) rep.matches.attempted.push_back(target_ids_[t]);
    const auto it = seen.find(target_ids_[t]);
    if (it == seen.end()) continue;
    const Eigen::Vector2d nu = it->second - h;
    if (!(nu.dot(predicted_.innovation_covariance[t].ldlt().solve(nu)) <= gate_)) {
      ++rep.gated_out;
      continue;
    }
    chosen.push_back(t);
    z_chosen.push_back(it->second);
  }
  std::vector<size_t> used;
  if (options_.one_point_ransac) {
    used = update_by_consensus(frame, chosen, z_chosen, &rep);
  } else {
    Eigen::VectorXd z(2 * static_cast<Eigen::Index>(chosen.size()));
    for (size_t k = 0; k < chosen.size(); ++k) z.segment<2>(2 * static_cast<Eigen::Index>(k)) = z_chosen[k];
    if (!chosen.empty()) run([&](Filter& f, StepForm form) { return f.update(chosen, z, form); }, false);
    for (size_t k = 0; k < chosen.size(); ++k) used.push_back(k);
  }
  for (size_t k : used)
    if (chosen[k] < feature_targets_) rep.matches.matched.push_back(target_ids_[chosen[k]]);
  manager_.record(frame, rep.matches);
  rep.measured = static_cast<long>(used.size());
  rep.tracked = rep.measured >= options_.min_matched_for_tracked && any_alive();
  return rep;
}

std::vector<size_t> Tracker::update_by_consensus(long frame, const std::vector<size_t>& chosen,
                                                 const std::vector<Eigen::Vector2d>& z_chosen, TrackerFrameReport* rep) {
  std::vector<size_t> used;
  std::vector<Filter*> who = alive();
  if (who.empty() || chosen.empty()) return used;
  const auto stack = [](const std::vector<Eigen::Vector2d>& v) {
    Eigen::VectorXd z(2 * static_cast<Eigen::Index>(v.size()));
    for (size_t k = 0; k < v.size(); ++k) z.segment<2>(2 * static_cast<Eigen::Index>(k)) = v[k];
    return z;
  };
  // The reference takes the decision; every filter gets the same updates.
  const uint64_t seed = options_.ransac_seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(frame);
  const OnePointConsensus c = select_low_innovation_inliers(*who[0], predicted_, chosen, z_chosen, options_.ransac, seed);
  rep->hypotheses = c.hypotheses;
  rep->hypothesis_failures = c.hypothesis_failures;
  std::vector<size_t> low;
  std::vector<Eigen::Vector2d> z_low;
  for (size_t k : c.low_innovation) {
    low.push_back(chosen[k]);
    z_low.push_back(z_chosen[k]);
    used.push_back(k);
  }
  const Eigen::VectorXd zl = stack(z_low);
  run([&](Filter& f, StepForm form) { return f.update(low, zl, form); }, false);

  // The rescue: the remaining matches predicted again after the update, those inside the gate
  // taken in one more update. Civera et al. rescue once; here it repeats while it finds some
  // (at most rescue_rounds): under a wide prior the consensus can be one cluster of the image,
  // whose update leaves the far inliers just outside the gate until the near ones are in.
  std::vector<size_t> left = c.remaining;  // indices into chosen
  for (int round = 0; round < options_.ransac.rescue_rounds && !left.empty() && any_alive(); ++round) {
    std::vector<MeasurementTarget> again;
    std::vector<Eigen::Vector2d> z_again;
    for (size_t k : left) {
      again.push_back(predicted_.targets[chosen[k]]);
      z_again.push_back(z_chosen[k]);
    }
    const PredictedMeasurements after = predict_in_every_filter(again);
    const std::vector<size_t> rescued = rescue_high_innovation_inliers(after, z_again, options_.ransac);
    if (rescued.empty()) break;
    std::vector<Eigen::Vector2d> z_resc;
    std::vector<bool> taken(left.size(), false);
    for (size_t j : rescued) {
      z_resc.push_back(z_again[j]);
      used.push_back(left[j]);
      taken[j] = true;
    }
    rep->rescued += static_cast<long>(rescued.size());
    const Eigen::VectorXd zr = stack(z_resc);
    run([&](Filter& f, StepForm form) { return f.update(rescued, zr, form); }, false);
    std::vector<size_t> still;
    for (size_t j = 0; j < left.size(); ++j)
      if (!taken[j]) still.push_back(left[j]);
    left.swap(still);
  }
  rep->ransac_rejected = static_cast<long>(left.size());
  std::sort(used.begin(), used.end());
  return used;
}

MapDecisions Tracker::manage(long frame, const std::vector<FeatureCandidate>& candidates) {
  frame_ = frame;
  MapDecisions applied;
  const std::vector<Filter*> who = alive();
  if (who.empty()) return applied;
  const Filter& ref = *who[0];
  // Predictions are of the layout before this frame's update, which does not change it.
  if (predicted_pixels_.size() != ref.state().layout.entries.size())
    predicted_pixels_.assign(ref.state().layout.entries.size(), Eigen::Vector2d::Constant(std::nan("")));
  std::vector<Eigen::Vector3d> known_positions;
  for (const KnownPoint& k : known_) known_positions.push_back(k.position);
  const MapDecisions d = manager_.decide(frame, ref, predicted_pixels_, candidates, known_positions);
  if (!d.delete_ids.empty()) {
    run(
        [&](Filter& f, StepForm) {
          StepResult r;
          const FeatureStatus st = f.delete_features(d.delete_ids);
          r.ok = st.ok;
          r.what = st.what;
          return r;
        },
        false);
    manager_.forget(d.delete_ids);
    applied.delete_ids = d.delete_ids;
  }
  for (long id : d.convert_ids) {
    bool refused = false;
    run(
        [id](Filter& f, StepForm form) {
          return feature_step([&](bool central) { return f.convert_to_xyz(id, central); }, form);
        },
        true, &refused);
    if (!refused) applied.convert_ids.push_back(id);
  }
  if (!d.add.empty()) {
    bool refused = false;
    run(
        [&](Filter& f, StepForm form) {
          return feature_step([&](bool central) { return f.add_inverse_depth_features(d.add, central); }, form);
        },
        true, &refused);
    if (!refused) applied.add = d.add;
  }
  // The layout changed: predictions of the old one must not be reused.
  predicted_pixels_.clear();
  return applied;
}

}  // namespace srslam
