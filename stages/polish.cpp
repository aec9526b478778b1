#include "stages/polish.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/pose.hpp"
#include "stages/features.hpp"
#include "stages/localize.hpp"
#include "stages/localize_detail.hpp"
#include "stages/rank.hpp"
#include "stages/region_search.hpp"

namespace binpick {

using localize_detail::Clock;
using localize_detail::Timings;
using localize_detail::coarseVerifyConfig;
using localize_detail::overlapFraction;
using localize_detail::setRefined;

namespace {
/// One polish of a frame's detections (polishDetections), step by step.
class Polish {
 public:
  Polish(const PreparedScene& scene, const std::vector<ClusterSearch>& searches,
         const ClusterSearch& residual_search, const std::vector<const ScenePatch*>& patch_of,
         std::vector<Detection>& accepted, std::vector<Detection>& rejected, const Model& model,
         const LocalizeConfig& config, Timings& timings)
      : scene(scene),
        searches(searches),
        residual_search(residual_search),
        patch_of(patch_of),
        accepted(accepted),
        rejected(rejected),
        model(model),
        config(config),
        timings(timings) {}

  void run() {
    nearMisses();
    findRivals();
    for (const std::size_t k : rescue) rescued.push_back(rejected[k]);  // none verified yet
    // Each detection is polished on its own: in parallel (the stage's time is its wall time,
    // not a sum).
    const auto p0 = Clock::now();
    const ScenePatch whole = wholeScene();
    polishAll(whole);
    timings.add("polish", std::chrono::duration<double, std::milli>(Clock::now() - p0).count());
    vetoByRivals();
    apply();
    const auto t0 = Clock::now();
    twins(whole);
    if (!model.twin_turns.empty())
      timings.add("twins", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }

 private:
  /// Near misses: refined hypotheses that failed verification with at least
  /// rescue_inlier_fraction, on parts with no verified detection (accepted, or rejected by the
  /// ranking: ambiguous, overlapping or merged); the best of each part. Into `rescue`.
  void nearMisses() {
    if (config.icp.rescue_inlier_fraction > 0) {
      const double merge = config.rank.merge_fraction * model.diameter;
      std::vector<Eigen::Vector3d> taken;
      for (const auto& d : accepted) taken.push_back(d.T_cam_obj * model.centroid);
      std::vector<std::size_t> near_misses;
      for (std::size_t k = 0; k < rejected.size(); ++k) {
        const Detection& d = rejected[k];
        if (d.verified)
          taken.push_back(d.T_cam_obj * model.centroid);
        else if (d.refined && d.inlier_fraction >= config.icp.rescue_inlier_fraction)
          near_misses.push_back(k);
      }
      std::stable_sort(near_misses.begin(), near_misses.end(), [&](std::size_t a, std::size_t b) {
        return rejected[a].inlier_fraction > rejected[b].inlier_fraction;
      });
      for (const std::size_t k : near_misses) {
        const Eigen::Vector3d c = rejected[k].T_cam_obj * model.centroid;
        if (std::any_of(taken.begin(), taken.end(),
                        [&](const Eigen::Vector3d& t) { return (t - c).norm() < merge; }))
          continue;
        rescue.push_back(k);
        taken.push_back(c);
      }
    }
  }

  /// Rivals: a pose flipped onto one face of a part can pass verification while the part's
  /// true pose failed short of the polish: refined and rejected, or stopped after the coarse
  /// pass. The best rivals of each accepted detection, and of each near miss (which the polish
  /// can make pass), are polished too; the ranking keeps the better. A refined rival competes
  /// with its coverage, or with its support at the coarse pass's distance against the
  /// detection's at the same; one stopped after the coarse pass with that support. Appended to
  /// `rescue`, what each rivals to `rival_of`.
  void findRivals() {
    if (config.icp.rival_coverage_ratio > 0) {
      const auto v0 = Clock::now();
      const double merge = config.rank.merge_fraction * model.diameter;
      const double turned = deg2rad(config.rank.ambiguity_deg);
      const VerifyConfig loose = coarseVerifyConfig(config);  // as the check before ICP
      // (A near miss is no rival of itself: it is not turned from its own pose.)
      const auto rivals_a = [&](const Detection& a, const Detection& d) {
        return !d.verified && (d.refined || d.coarse_only) &&
               (d.T_cam_obj * model.centroid - a.T_cam_obj * model.centroid).norm() < merge &&
               rivalTurn(model, a.T_cam_obj, d.T_cam_obj) > turned;
      };
      // Of each accepted detection (and each near miss: the polish can make a flipped pose pass
      // as well): the best refined rival by coverage, the best refined one by support at the
      // coarse distance (a refinement that ended a little off covers little, but its support
      // there is the part's), and the best stopped after the coarse pass by that support
      // (coverage and support do not compare).
      const std::size_t near_misses = config.icp.near_miss_rivals ? rescue.size() : 0;
      const std::size_t targets = accepted.size() + near_misses;
      std::vector<std::array<std::size_t, 3>> rivals(
          targets, {rejected.size(), rejected.size(), rejected.size()});
      tbb::parallel_for(std::size_t{0}, targets, [&](std::size_t i) {
        const Detection& a =
            i < accepted.size() ? accepted[i] : rejected[rescue[i - accepted.size()]];
        std::size_t& refined = rivals[i][0];
        for (std::size_t k = 0; k < rejected.size(); ++k) {
          const Detection& d = rejected[k];
          if (d.refined && rivals_a(a, d) &&
              d.coverage >= config.icp.rival_coverage_ratio * a.coverage &&
              (refined == rejected.size() || d.coverage > rejected[refined].coverage))
            refined = k;
        }
        std::size_t& coarse = rivals[i][1];
        std::size_t& supported = rivals[i][2];
        int a_support = -1, best_support = 0, best_refined_support = 0;
        for (std::size_t k = 0; k < rejected.size(); ++k) {
          const Detection& d = rejected[k];
          if (!rivals_a(a, d)) continue;  // refined or stopped after the coarse pass
          if (a_support < 0)
            a_support = verifyHypothesis(model, a.T_cam_obj, scene.view, loose).supported;
          const int support = verifyHypothesis(model, d.T_cam_obj, scene.view, loose).supported;
          if (support < config.icp.rival_coverage_ratio * a_support) continue;
          if (d.coarse_only && support > best_support) {
            coarse = k;
            best_support = support;
          } else if (d.refined && support > best_refined_support) {
            supported = k;
            best_refined_support = support;
          }
        }
      });
      rival_of.assign(rescue.size(), -1);
      for (std::size_t i = 0; i < rivals.size(); ++i)
        for (const std::size_t best : rivals[i])
          if (best < rejected.size() &&
              std::find(rescue.begin(), rescue.end(), best) == rescue.end()) {
            rescue.push_back(best);
            rival_of.push_back(static_cast<int>(i));
          }
      timings.add("rivals", std::chrono::duration<double, std::milli>(Clock::now() - v0).count());
    }
  }

  /// On the whole scene (icp.polish_on_scene): the residual search's patch when it had one,
  /// else one with the normals the searches computed. Empty (each detection's region then) when
  /// not polishing on the scene, or with nothing to polish.
  ScenePatch wholeScene() {
    ScenePatch whole;
    if (config.icp.polish_on_scene && scene.searched && !scene.searched->empty() &&
        !(accepted.empty() && rescue.empty())) {
      if (residual_search.patch.cloud == scene.searched) {
        whole = residual_search.patch;
      } else {
        NormalCloudPtr normals = residual_search.normals;  // the residual search's, if it ran
        if (!normals || normals->size() != scene.searched->size())
          normals = searchedNormals(scene, searches, config);
        if (!normals) {
          const auto n0 = Clock::now();
          normals = estimateNormals(*scene.searched, config.normals, scene.grid);
          timings.add("normals",
                      std::chrono::duration<double, std::milli>(Clock::now() - n0).count());
        }
        whole = makeScenePatch(scene.searched, normals, scene.grid);
      }
      if (scene.dropped && !scene.dropped->empty()) {
        auto surface = std::make_shared<Cloud>(*scene.searched);
        *surface += *scene.dropped;
        whole.surface = surface;
      }
    }
    return whole;
  }

  /// The polish of every accepted and rescued detection, in parallel, on `whole` or else its
  /// region; one that passes verification takes the polished pose, a rescued one that does not
  /// leaves it in `failed` and `failed_pose` (when its polish converged).
  void polishAll(const ScenePatch& whole) {
    n_accepted = accepted.size();
    failed.assign(rescued.size(), Verification{});
    failed_pose.assign(rescued.size(), std::nullopt);
    tbb::parallel_for(std::size_t{0}, n_accepted + rescued.size(), [&](std::size_t k) {
      Detection& d = k < n_accepted ? accepted[k] : rescued[k - n_accepted];
      const ScenePatch* patch =
          whole.cloud ? &whole : patch_of[static_cast<std::size_t>(d.cluster)];
      if (!patch) return;
      auto icp = polishIcp(model, *patch, d.T_cam_obj, config.icp);
      const auto ver = verifyHypothesis(model, icp.T, scene.view, config.verify);
      if (!icp.converged || !ver.accepted) {  // keep the pose that passed
        if (k >= n_accepted && icp.converged) {
          failed[k - n_accepted] = ver;
          failed_pose[k - n_accepted] = icp.T;
        }
        return;
      }
      icp.T_icp = icp.T * d.T_init.inverse();       // eq. 18 from the hypothesis
      setRefined(d, icp, ver);
    });
  }

  /// A rival that still fails, but comes within icp.rival_inlier_fraction of passing and
  /// covers more of the scene than the detection it rivals, leaves that part ambiguous: the
  /// reasons into `vetoed` (of an accepted detection) and `vetoed_rescue` (of a rescued one).
  void vetoByRivals() {
    vetoed.assign(n_accepted, std::string());
    vetoed_rescue.assign(rescued.size(), std::string());
    const auto crowds = [&](std::size_t k, std::size_t target) {
      if (!(config.rank.max_interpenetration < 1.0) || !failed_pose[k]) return false;
      const Eigen::Isometry3d& T = *failed_pose[k];
      for (std::size_t o = 0; o < n_accepted; ++o)
        if (o != target && vetoed[o].empty() &&
            overlapFraction(model, T, accepted[o].T_cam_obj, config.rank.interpenetration_mm) >
                config.rank.max_interpenetration)
          return true;
      return false;
    };
    for (std::size_t k = 0; k < rival_of.size() && k < rescued.size(); ++k) {
      if (rival_of[k] < 0 || rescued[k].verified) continue;
      const Verification& v = failed[k];
      const auto i = static_cast<std::size_t>(rival_of[k]);
      // The rival of a near miss (its index past the accepted ones): the near miss, rescued
      // by the polish, is what it would leave ambiguous.
      const Detection& target = i < n_accepted ? accepted[i] : rescued[i - n_accepted];
      if (v.judged == 0 || v.inlier_fraction < config.icp.rival_inlier_fraction ||
          !(v.coverage > target.coverage))
        continue;
      if (i >= n_accepted && !target.verified) continue;  // nothing passed that it could veto
      // A rival that would overlap another accepted part is no pose of this one: rigid parts
      // do not interpenetrate (rank.max_interpenetration).
      if (crowds(k, i)) continue;
      char why[200];
      std::snprintf(why, sizeof why,
                    "ambiguous: a rival pose on the same part covers more of the scene (%.3f > "
                    "%.3f) at inlier fraction %.3f",
                    v.coverage, target.coverage, v.inlier_fraction);
      (i < n_accepted ? vetoed[i] : vetoed_rescue[i - n_accepted]) = why;
    }
  }

  /// The rescued that passed join `accepted` (out of `rejected`), the vetoed leave it; then
  /// the ranking again, or the sort by score when nothing moved.
  void apply() {
    std::vector<std::size_t> gone;  // rescued: out of `rejected`
    for (std::size_t k = 0; k < rescued.size(); ++k) {
      if (!vetoed_rescue[k].empty()) {  // polished and verified, but ambiguous
        Detection& d = rejected[rescue[k]];
        d = rescued[k];
        d.accepted = false;
        d.reason = vetoed_rescue[k];
        continue;
      }
      if (!rescued[k].verified) continue;  // the polish did not make it pass
      rescued[k].rescued = true;
      accepted.push_back(rescued[k]);
      gone.push_back(rescue[k]);
    }
    std::sort(gone.rbegin(), gone.rend());
    for (const std::size_t k : gone)
      rejected.erase(rejected.begin() + static_cast<std::ptrdiff_t>(k));
    bool any_vetoed = false;
    for (std::size_t i = n_accepted; i-- > 0;) {
      if (vetoed[i].empty()) continue;
      accepted[i].accepted = false;
      accepted[i].reason = vetoed[i];
      rejected.push_back(accepted[i]);
      accepted.erase(accepted.begin() + static_cast<std::ptrdiff_t>(i));
      any_vetoed = true;
    }
    if (!gone.empty() || any_vetoed) {
      // The rescued lie on parts without another detection, but may overlap one.
      rankDetections(accepted, rejected, model, config.rank);
    } else {
      std::stable_sort(accepted.begin(), accepted.end(),
                       [](const Detection& a, const Detection& b) { return a.score > b.score; });
    }
  }

  /// Twins (model.twin_turns): a part symmetric but for a small feature (a hole off centre),
  /// or seen from a side whose outline is symmetric (a domed cover from below), verifies nearly
  /// as well turned by such a turn, and only that feature tells the two apart, if anything does.
  /// Each accepted detection is verified turned by each twin turn; the turned poses that come
  /// within half of its support are polished and verified again. The pose that explains the
  /// scene best (supported minus violated points) stays, and when the runner-up comes within 1 %
  /// of the judged points (at least 5) the part is ambiguous: no pick rather than a turned one.
  void twins(const ScenePatch& whole) {
    if (model.twin_turns.empty() || accepted.empty()) return;
    const double same = deg2rad(1.0);
    const std::vector<Eigen::Isometry3d>& turns = model.twin_turns;
    std::vector<std::string> why(accepted.size());
    tbb::parallel_for(std::size_t{0}, accepted.size(), [&](std::size_t k) {
      Detection& d = accepted[k];
      const ScenePatch* patch = whole.cloud ? &whole : patch_of[static_cast<std::size_t>(d.cluster)];
      if (!patch) return;
      const Verification own = verifyHypothesis(model, d.T_cam_obj, scene.view, config.verify);
      const auto net = [](const Verification& v) { return v.supported - v.violated; };
      int best = net(own), second = -(1 << 30);
      std::optional<std::pair<IcpResult, Verification>> winner;
      for (const auto& g : turns) {
        const Verification first =
            verifyHypothesis(model, d.T_cam_obj * g, scene.view, config.verify);
        if (net(first) < net(own) / 2) continue;  // the turn shows, and fails by far
        auto icp = polishIcp(model, *patch, d.T_cam_obj * g, config.icp);
        if (!icp.converged) continue;
        const Verification ver = verifyHypothesis(model, icp.T, scene.view, config.verify);
        if (poseError(model, icp.T, d.T_cam_obj).second < same) continue;  // slid back
        const int n = net(ver);
        if (n > best) {
          second = best;
          best = n;
          if (ver.accepted) winner.emplace(std::move(icp), ver);
          else winner.reset();
        } else {
          second = std::max(second, n);
        }
      }
      const int margin = std::max(5, static_cast<int>(0.01 * own.judged));
      if (best - second < margin) {
        char b[160];
        std::snprintf(b, sizeof b,
                      "ambiguous: turned by a twin turn it explains the scene as well (%d "
                      "against %d supported minus violated points)",
                      second, best);
        why[k] = b;
      } else if (winner) {
        winner->first.T_icp = winner->first.T * d.T_init.inverse();  // eq. 18
        setRefined(d, winner->first, winner->second);
      } else if (best != net(own)) {
        why[k] = "ambiguous: turned by a twin turn it explains the scene better, but fails "
                 "verification there";
      }
    });
    for (std::size_t i = accepted.size(); i-- > 0;) {
      if (why[i].empty()) continue;
      accepted[i].accepted = false;
      accepted[i].reason = why[i];
      rejected.push_back(accepted[i]);
      accepted.erase(accepted.begin() + static_cast<std::ptrdiff_t>(i));
    }
    std::stable_sort(accepted.begin(), accepted.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
  }

  const PreparedScene& scene;
  const std::vector<ClusterSearch>& searches;
  const ClusterSearch& residual_search;
  const std::vector<const ScenePatch*>& patch_of;  // per region: its patch, null for none
  std::vector<Detection>& accepted;
  std::vector<Detection>& rejected;
  const Model& model;
  const LocalizeConfig& config;
  Timings& timings;
  std::vector<std::size_t> rescue;  // into `rejected`: the near misses, then the rivals
  // Per entry of `rescue`: what it rivals, -1 for none: an accepted detection (its index), or
  // a near miss (the number of accepted detections plus its index in `rescue`).
  std::vector<int> rival_of;
  std::vector<Detection> rescued;   // copies of `rescue`'s, polished
  std::size_t n_accepted = 0;       // before the rescued join
  std::vector<Verification> failed;  // of a rescue the polish did not pass
  std::vector<std::optional<Eigen::Isometry3d>> failed_pose;  // ... its pose
  std::vector<std::string> vetoed;         // per accepted detection: why a rival vetoes it
  std::vector<std::string> vetoed_rescue;  // per rescued one
};
}  // namespace

void polishDetections(const PreparedScene& scene, const std::vector<ClusterSearch>& searches,
                      const ClusterSearch& residual_search,
                      const std::vector<const ScenePatch*>& patch_of,
                      std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                      const Model& model, const LocalizeConfig& config, Timings& timings) {
  Polish(scene, searches, residual_search, patch_of, accepted, rejected, model, config, timings)
      .run();
}

}  // namespace binpick
