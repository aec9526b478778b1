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
    const auto s0 = Clock::now();
    if (axisSweep(whole))
      timings.add("axis_sweep",
                  std::chrono::duration<double, std::milli>(Clock::now() - s0).count());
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
      const int margin = ambiguityMargin(own);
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
    rejectFlagged(why);
  }

  /// The axis sweep (icp.axis_sweep). With an n-fold axis (n >= 2) each accepted detection is
  /// verified turned about that axis by every step in (0, 2 pi / n), a step moving the model's
  /// outermost point (from the axis) by half of model.verify_spacing_mm; with a continuous axis
  /// (a pipe, a rod), slid along it by every step of that spacing up to half the part's length
  /// either way (what tells a slide is where the part ends, a row of points a step). When the
  /// best of these explains the scene better (supported minus violated points) by the twins'
  /// margin, it is polished, and taken when it passes and still does. Then the moves more than 1.5
  /// steps from the pose (turns modulo 2 pi / n) are its rivals: when the best of them, polished,
  /// explains the scene as well as the pose, within the margin, and does not slide back to it, the
  /// part is ambiguous. False when the part has no axis.
  bool axisSweep(const ScenePatch& whole) {
    const SymmetryGroup& g = model.symmetry;
    if (!config.icp.axis_sweep || g.order == 1 || accepted.empty()) return false;
    const bool slide = g.order == 0;
    double radius = 0, low = 0, high = 0;
    for (const auto& p : model.verify_points->points) {
      const Eigen::Vector3d q = p.getVector3fMap().cast<double>() - g.center;
      radius = std::max(radius, (q - q.dot(g.axis) * g.axis).norm());
      low = std::min(low, q.dot(g.axis));
      high = std::max(high, q.dot(g.axis));
    }
    const double half_spacing = 0.5 * config.model.verify_spacing_mm;
    // The moves: turns in (0, period), or slides in [-reach, reach], `step` apart.
    const double period = slide ? 0.0 : 2 * kPi / g.order;
    const double reach = 0.5 * (high - low);
    if (slide ? !(reach > 2 * half_spacing) : !(radius > 0)) return false;
    const double step = slide ? 2 * half_spacing : std::min(period / 4, half_spacing / radius);
    std::vector<double> moves;
    if (slide)
      for (double x = step; x <= reach; x += step) moves.insert(moves.end(), {x, -x});
    else
      for (double x = step; x < period - 0.5 * step; x += step) moves.push_back(x);
    const auto motion = [&](double x) -> Eigen::Isometry3d {
      if (slide) return Eigen::Isometry3d(Eigen::Translation3d(x * g.axis));
      return Eigen::Translation3d(g.center) * Eigen::AngleAxisd(x, g.axis) *
             Eigen::Translation3d(-g.center);
    };
    // How far a move lies from the pose, in steps (a turn modulo the period).
    const auto apart = [&](double x) {
      if (slide) return std::abs(x) / step;
      const double r = std::fmod(std::fmod(x, period) + period, period);
      return std::min(r, period - r) / step;
    };
    const auto net = [](const Verification& v) { return v.supported - v.violated; };
    std::vector<std::string> why(accepted.size());
    tbb::parallel_for(std::size_t{0}, accepted.size(), [&](std::size_t k) {
      Detection& d = accepted[k];
      const ScenePatch* patch =
          whole.cloud ? &whole : patch_of[static_cast<std::size_t>(d.cluster)];
      if (!patch) return;
      Verification own = verifyHypothesis(model, d.T_cam_obj, scene.view, config.verify);
      std::vector<std::pair<int, double>> tried;  // (net, move)
      for (const double x : moves)
        tried.emplace_back(
            net(verifyHypothesis(model, d.T_cam_obj * motion(x), scene.view, config.verify)), x);
      const auto best = std::max_element(tried.begin(), tried.end());
      if (best == tried.end()) return;
      if (best->first >= net(own) + ambiguityMargin(own)) {  // better: polished, taken if it holds
        auto icp = polishIcp(model, *patch, d.T_cam_obj * motion(best->second), config.icp);
        if (icp.converged) {
          const Verification ver = verifyHypothesis(model, icp.T, scene.view, config.verify);
          if (ver.accepted && net(ver) >= net(own) + ambiguityMargin(own)) {
            // The moves were measured from the old pose: the rivals below are measured from the
            // new one (about or along the same axis).
            const Eigen::Isometry3d moved = d.T_cam_obj.inverse() * icp.T;
            double by = moved.translation().dot(g.axis);
            if (!slide) {
              const Eigen::AngleAxisd aa(moved.linear());
              by = aa.axis().dot(g.axis) >= 0 ? aa.angle() : -aa.angle();
            }
            icp.T_icp = icp.T * d.T_init.inverse();  // eq. 18
            setRefined(d, icp, ver);
            own = ver;
            for (auto& t : tried) t.second -= by;
          }
        }
      }
      int rival = -(1 << 30);
      double rival_move = 0;
      for (const auto& [n, x] : tried)
        if (apart(x) > 1.5 && n > rival) {
          rival = n;
          rival_move = x;
        }
      if (rival < net(own) - ambiguityMargin(own)) return;  // no other move comes close
      const auto icp = polishIcp(model, *patch, d.T_cam_obj * motion(rival_move), config.icp);
      int polished = rival;
      if (icp.converged) {
        const Eigen::Isometry3d back = d.T_cam_obj.inverse() * icp.T;
        const double left = slide ? std::abs(back.translation().dot(g.axis)) / step
                                  : poseError(model, icp.T, d.T_cam_obj).second / step;
        if (left <= 1.5) return;  // it slid back: the pose's own basin after all
        polished = net(verifyHypothesis(model, icp.T, scene.view, config.verify));
        if (polished < net(own) - ambiguityMargin(own)) return;  // polished, it falls behind
      }
      char b[200];
      if (slide)
        std::snprintf(b, sizeof b,
                      "ambiguous: slid %.0f mm along its axis it explains the scene as well "
                      "(%d against %d supported minus violated points)",
                      rival_move, polished, net(own));
      else
        std::snprintf(b, sizeof b,
                      "ambiguous: turned %.0f deg about its axis it explains the scene as well "
                      "(%d against %d supported minus violated points)",
                      rad2deg(rival_move), polished, net(own));
      why[k] = b;
    });
    rejectFlagged(why);
    return true;
  }

  /// Each accepted detection with a reason in `why` (one per detection) goes to `rejected` with
  /// it; the others are sorted by score again.
  void rejectFlagged(const std::vector<std::string>& why) {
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

  /// How much better one pose must explain the scene than another (supported minus violated
  /// points) to be told from it: 1 % of the points judged, at least 5.
  static int ambiguityMargin(const Verification& v) {
    return std::max(5, static_cast<int>(0.01 * v.judged));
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
