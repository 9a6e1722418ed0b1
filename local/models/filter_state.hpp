#pragma once
// The state every filter shares: map first, camera last (docs/algorithm.md §1). The ordering is
// what makes the structured predict and the inverse-depth initialisation cheap.
//   x = [ X_1 … X_m | r(3) δφ(3) v(3) ω(3) ]
// A map entry is an XYZ point (3) or an inverse-depth point stored as [θ(2), ρ, T_FO(3)].
#include <Eigen/Core>
#include <vector>

namespace srslam {

constexpr Eigen::Index kCameraDim = 12;
constexpr Eigen::Index kProcessNoiseDim = 6;
// Offsets inside the camera block.
constexpr Eigen::Index kCamPos = 0, kCamRot = 3, kCamVel = 6, kCamAngVel = 9;

enum class MapEntryKind { xyz, inverse_depth };

inline Eigen::Index entry_dim(MapEntryKind k) { return k == MapEntryKind::xyz ? 3 : 6; }

struct MapEntry {
  long id = 0;
  MapEntryKind kind = MapEntryKind::xyz;
  Eigen::Index offset = 0;  // first state index of the entry
};

// Where each feature lives in the state vector.
struct MapLayout {
  std::vector<MapEntry> entries;
  Eigen::Index map_dim() const {
    return entries.empty() ? 0 : entries.back().offset + entry_dim(entries.back().kind);
  }
  Eigen::Index state_dim() const { return map_dim() + kCameraDim; }
  Eigen::Index camera_offset() const { return map_dim(); }
};

// A thing that can be measured: a map entry in the state, or a known reference point, which
// is a constant of the measurement model (never a zero-variance state).
struct MeasurementTarget {
  enum class Kind { state_entry, known_point } kind = Kind::state_entry;
  size_t entry = 0;                                  // index into MapLayout::entries
  Eigen::Vector3d known_point = Eigen::Vector3d::Zero();
};

// A feature to start from one observation (the undelayed inverse-depth initialisation).
struct NewFeature {
  long id = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // as observed: distorted, OpenCV convention
  // ρ0 of this feature, 1/(map unit) (local/features/scene_depth.hpp); ≤ 0: the filter's
  // configured prior. Its σ_ρ keeps the configured prior's ratio σ_ρ/ρ0.
  double inverse_depth = 0.0;
};

}  // namespace srslam
