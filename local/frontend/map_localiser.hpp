#pragma once
// Tracking a new video in a saved map without changing it (srslam run --map DIR --localise):
// each frame's corners are described the way the map's features were (upright ORB,
// orb_appearance.hpp), matched to the map's landmarks, and the camera is the PnP solution of
// the matches that a RANSAC keeps. Within max_frames_guided_blind frames of the last localised
// pose the matching is guided: a landmark is looked for only around where that pose projects
// it. When the guided search fails, or there is no recent pose (the first frame, a long loss),
// every landmark is a candidate for every corner: the relocalisation by appearance, whose
// answer must still be near a recent pose. Nothing is added to the map.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "common/camera.hpp"
#include "common/se3.hpp"
#include "local/frontend/feature_detection.hpp"
#include "local/frontend/orb_appearance.hpp"

namespace srslam {

struct MapLandmark {
  long id = 0;
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();
  OrbDescriptor descriptor{};
};

struct MapLocaliserOptions {
  FeatureDetectionOptions detection;  // corners over the whole image (see the constructor)
  OrbAppearanceOptions appearance;    // must be the map's: the same test pattern and size
  int max_hamming_bits = 60;          // a match is at most this far, of 256 bits
  double ratio = 0.8;                 // and clearly better than the second best candidate
  double guided_radius_px = 24.0;     // guided: a landmark's corner lies this close to its projection,
                                      // and that much further for each frame since the last pose
  int max_frames_guided_blind = 10;   // the guided search goes on this long after the last pose
  // Within that time a pose must stay near the last one: a PnP of landmarks at similar depths
  // has a second, mirrored solution that fits them about as well.
  double max_rotation_step_deg = 5.0;         // per frame since the last pose
  double max_translation_step_of_depth = 0.05;  // per frame, as a fraction of the inliers' median depth
  double ransac_threshold_px = 4.0;   // an inlier reprojects this close, in pixels
  int ransac_iterations = 300;
  int min_inliers = 15;               // fewer: the frame is not relocalised (a search of the whole map)
  // The guided search has the motion's prior beside the geometry, so fewer inliers suffice.
  int min_inliers_guided = 8;
};

struct Localisation {
  bool localised = false;
  SE3 T_W_C;          // camera to world of the map, when localised
  int corners = 0;    // described in the frame
  int matches = 0;    // offered to the RANSAC
  int inliers = 0;
  bool guided = false;  // the matches came from the guided search
};

class MapLocaliser {
 public:
  MapLocaliser(const PinholeRadTanCamera& camera, std::vector<MapLandmark> landmarks,
               const MapLocaliserOptions& options = {});

  // One 8-bit grey frame of the calibration's size.
  Localisation localise(const cv::Mat& gray);
  size_t landmarks() const { return landmarks_.size(); }

 private:
  struct Match {
    size_t landmark = 0;
    Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  };
  std::vector<Match> match_guided(const std::vector<Eigen::Vector2d>& pixels,
                                  const std::vector<DescribedPixel>& described, const SE3& T_W_C,
                                  double radius_px) const;
  std::vector<Match> match_all(const std::vector<DescribedPixel>& described,
                               const std::vector<Eigen::Vector2d>& pixels) const;
  // PnP in the undistorted normalised plane; empty when fewer than min_inliers. The inliers'
  // median depth goes to *depth.
  std::optional<SE3> solve(const std::vector<Match>& matches, int min_inliers, int* inliers, double* depth) const;
  // Whether `pose` is within the steps allowed from `predicted`.
  bool near_prediction(const SE3& pose, const SE3& predicted, double depth) const;

  const PinholeRadTanCamera& camera_;
  std::vector<MapLandmark> landmarks_;
  MapLocaliserOptions options_;
  OrbDescriber describer_;
  // The last localised pose and how many frames ago it was: the guided search looks around it.
  std::optional<SE3> last_;
  int frames_since_last_ = 0;
};

}  // namespace srslam
