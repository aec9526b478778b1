#include "stages/ppf.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace binpick {

std::vector<int> voxelSample(const Cloud& cloud, const NormalCloud& normals, double step) {
  std::unordered_map<std::uint64_t, std::pair<int, double>> best;
  best.reserve(cloud.size() / 4 + 1);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    const auto& n = normals[i];
    if (!pcl::isFinite(p) || !std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) ||
        !std::isfinite(n.normal_z))
      continue;
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>() / step;
    const Eigen::Vector3d f = q.array().floor();
    const auto key =
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.x()) & 0x1fffff) << 42) |
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.y()) & 0x1fffff) << 21) |
        (static_cast<std::uint64_t>(static_cast<std::int64_t>(f.z()) & 0x1fffff));
    const double d = (q - f - Eigen::Vector3d::Constant(0.5)).squaredNorm();
    auto [it, inserted] = best.try_emplace(key, static_cast<int>(i), d);
    if (!inserted && d < it->second.second) it->second = {static_cast<int>(i), d};
  }
  std::vector<int> out;
  out.reserve(best.size());
  for (const auto& kv : best) out.push_back(kv.second.first);
  std::sort(out.begin(), out.end());  // deterministic order
  return out;
}

namespace {
constexpr double kTwoPi = 2.0 * 3.14159265358979323846;

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Drost et al. eq. 1: F = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2)).
Eigen::Vector4d feature(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1,
                        const Eigen::Vector3d& p2, const Eigen::Vector3d& n2) {
  const Eigen::Vector3d d = p2 - p1;
  return {d.norm(), angleBetween(n1, d), angleBetween(n2, d), angleBetween(n1, n2)};
}

/// Moves p to the origin and turns n onto +x (Drost et al. sec. 3.3).
Eigen::Isometry3d toLocal(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = -(T.linear() * p);
  return T;
}

/// Angle of a point about +x after toLocal.
double alphaOf(const Eigen::Isometry3d& T, const Eigen::Vector3d& q) {
  const Eigen::Vector3d l = T * q;
  return std::atan2(l.z(), l.y());
}

/// Fine step of an angle in [-pi, pi) (alpha_steps over 2 pi), in [0, steps).
int alphaStep(double alpha, int steps) {
  int a = static_cast<int>(std::floor((alpha + kTwoPi / 2) / kTwoPi * steps));
  if (a >= steps) a -= steps;
  if (a < 0) a += steps;
  return a;
}

/// The feature's own cell, plus the nearer neighbour along each dimension whose value lies
/// within a third of a step of the border (Vidal et al. 2018, sec. 3.2): up to 16 cells.
int neighbourCells(const PpfModel& m, const Eigen::Vector4d& f, double astep, long* cells) {
  int idx[4][2];
  int count[4];
  const double v[4] = {f[0] / m.distance_step, f[1] / astep, f[2] / astep, f[3] / astep};
  for (int k = 0; k < 4; ++k) {
    const double fl = std::floor(v[k]);
    const double frac = v[k] - fl;
    idx[k][0] = static_cast<int>(fl);
    count[k] = 1;
    if (frac < 1.0 / 3.0 && idx[k][0] > 0)
      idx[k][count[k]++] = idx[k][0] - 1;
    else if (frac > 2.0 / 3.0)
      idx[k][count[k]++] = idx[k][0] + 1;
  }
  int n = 0;
  for (int a = 0; a < count[0]; ++a)
    for (int b = 0; b < count[1]; ++b)
      for (int c = 0; c < count[2]; ++c)
        for (int d = 0; d < count[3]; ++d) {
          const long cell = m.cellOf(idx[0][a], idx[1][b], idx[2][c], idx[3][d]);
          if (cell >= 0) cells[n++] = cell;
        }
  return n;
}
}  // namespace

std::shared_ptr<const PpfModel> buildPpfModel(const Cloud& points, const NormalCloud& normals,
                                              double diameter, const PpfConfig& config) {
  if (points.empty() || normals.size() != points.size() || !(diameter > 0))
    throw std::invalid_argument("PPF model needs points with normals");
  if (config.angle_bins < 4 || config.angle_bins > 360 || !(config.sampling_fraction >= 0.01))
    throw std::invalid_argument("PPF: angle_bins must be 4-360 and sampling_fraction >= 0.01");
  auto m = std::make_shared<PpfModel>();
  m->diameter = diameter;
  m->distance_step = config.sampling_fraction * diameter;
  m->angle_bins = config.angle_bins;
  const auto idx = voxelSample(points, normals, m->distance_step);
  m->points = std::make_shared<Cloud>(points, idx);
  m->normals = std::make_shared<NormalCloud>(normals, idx);
  const std::size_t n = m->points->size();
  std::vector<Eigen::Vector3d> P(n), N(n);
  for (std::size_t i = 0; i < n; ++i) {
    P[i] = (*m->points)[i].getVector3fMap().cast<double>();
    N[i] = (*m->normals)[i].getNormalVector3fMap().cast<double>().normalized();
    m->to_local.push_back(toLocal(P[i], N[i]));
  }
  const double astep = kTwoPi / config.angle_bins;
  m->distance_cells = static_cast<int>(diameter / m->distance_step) + 2;
  m->angle_cells = config.angle_bins / 2 + 2;
  // A power of two per bin (2^11 for 30 bins: 0.006 deg), so a vote's bin is a shift.
  m->alpha_shift = 0;
  while ((config.angle_bins << (m->alpha_shift + 1)) <= 65535) ++m->alpha_shift;
  m->alpha_steps = config.angle_bins << m->alpha_shift;
  const std::size_t cells =
      static_cast<std::size_t>(m->distance_cells) *
      static_cast<std::size_t>(m->angle_cells * m->angle_cells * m->angle_cells);
  // Two passes (count, then place) fill each cell's run in pair order.
  std::vector<std::int32_t> cell_of(n * n, -1);  // pair -> cell
  m->first.assign(cells + 1, 0);
  for (std::size_t r = 0; r < n; ++r)
    for (std::size_t i = 0; i < n; ++i) {
      if (i == r) continue;
      const Eigen::Vector4d f = feature(P[r], N[r], P[i], N[i]);
      const long c =
          m->cellOf(static_cast<int>(f[0] / m->distance_step), static_cast<int>(f[1] / astep),
                    static_cast<int>(f[2] / astep), static_cast<int>(f[3] / astep));
      cell_of[r * n + i] = static_cast<std::int32_t>(c);
      if (c >= 0) ++m->first[static_cast<std::size_t>(c) + 1];
    }
  for (std::size_t c = 0; c < cells; ++c) m->first[c + 1] += m->first[c];
  m->entries.resize(m->first[cells]);
  std::vector<std::uint32_t> fill(m->first.begin(), m->first.end() - 1);
  for (std::size_t r = 0; r < n; ++r)
    for (std::size_t i = 0; i < n; ++i) {
      const std::int32_t c = cell_of[r * n + i];
      if (c < 0) continue;
      m->entries[fill[static_cast<std::size_t>(c)]++] = {
          static_cast<std::uint32_t>(r * static_cast<std::size_t>(config.angle_bins)),
          static_cast<std::uint16_t>(alphaStep(alphaOf(m->to_local[r], P[i]), m->alpha_steps))};
    }
  return m;
}

std::vector<Hypothesis> matchPpf(const PpfModel& model, const Cloud& scene,
                                 const NormalCloud& normals, const PpfConfig& config) {
  std::vector<Hypothesis> out;
  if (scene.size() != normals.size() || scene.empty() || model.points->empty()) return out;
  const auto idx = voxelSample(scene, normals, model.distance_step);
  const std::size_t n = idx.size();
  if (n < 3) return out;
  std::vector<Eigen::Vector3d> P(n), N(n);
  for (std::size_t i = 0; i < n; ++i) {
    P[i] = scene[static_cast<std::size_t>(idx[i])].getVector3fMap().cast<double>();
    N[i] = normals[static_cast<std::size_t>(idx[i])]
               .getNormalVector3fMap()
               .cast<double>()
               .normalized();
  }
  const int bins = config.angle_bins;
  const double astep = kTwoPi / bins;
  const std::size_t m = model.points->size();
  const std::size_t cells = m * static_cast<std::size_t>(bins);
  const double d2max = model.diameter * model.diameter;
  const int steps = model.alpha_steps, half = steps / 2, bin_shift = model.alpha_shift;
  if (bins != model.angle_bins || steps != bins << bin_shift) return out;  // built for other bins

  struct Vote {
    Eigen::Isometry3d pose;
    int votes;
  };
  // Reference points vote independently (each has its own accumulator), so they run in
  // parallel; their peaks are kept per reference and joined in reference order, which makes the
  // result independent of the schedule.
  const std::size_t stride = static_cast<std::size_t>(std::max(1, config.reference_stride));
  const std::size_t references = (n + stride - 1) / stride;
  std::vector<std::vector<Vote>> peaks_of(references);
  // The most crowded cells hold the pairs of two points on one flat face: each one fits every
  // point of every face at every angle. Leaving them out made the voting 26x faster at 960x600
  // and 13x at full frame, and found more parts on the suites (bench/RESULTS.md); a likely
  // reason is that their mass buried the peaks of the pairs that span two faces.
  const std::uint32_t max_cell = config.max_cell_pairs > 0
                                     ? static_cast<std::uint32_t>(config.max_cell_pairs)
                                     : std::numeric_limits<std::uint32_t>::max();
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, references, 4),
      [&](const tbb::blocked_range<std::size_t>& range) {
        std::vector<float> acc(cells);
        std::vector<std::uint32_t> stamp(cells, 0);  // one vote per scene pair and cell
        std::uint32_t pair_id = 0;
        for (std::size_t ri = range.begin(); ri != range.end(); ++ri) {
          const std::size_t r = ri * stride;
          std::fill(acc.begin(), acc.end(), 0.0f);
          const Eigen::Isometry3d Ts = toLocal(P[r], N[r]);
          for (std::size_t i = 0; i < n; ++i) {
            if (i == r || (P[i] - P[r]).squaredNorm() > d2max) continue;
            const Eigen::Vector4d f = feature(P[r], N[r], P[i], N[i]);
            long keys[16];
            const int nk = neighbourCells(model, f, astep, keys);
            const int alpha_s = alphaStep(alphaOf(Ts, P[i]), steps);
            ++pair_id;
            for (int k = 0; k < nk; ++k) {
              const std::uint32_t first = model.first[static_cast<std::size_t>(keys[k])];
              const std::uint32_t count =
                  model.first[static_cast<std::size_t>(keys[k]) + 1] - first;
              if (count == 0 || count > max_cell) continue;
              // Cells crowded by flat-face pairs (but not beyond max_cell) say little: their
              // votes are weighted down in inverse proportion to their size.
              const bool crowded = count > static_cast<std::uint32_t>(config.max_bucket);
              float weight = crowded
                                 ? static_cast<float>(config.max_bucket) / static_cast<float>(count)
                                 : 1.0f;
              std::uint32_t begin = first, step = 1;
              if (crowded && config.sample_crowded) {
                // Every step-th pair, from an offset that depends on the scene pair only (not on
                // the schedule), each with the weight the whole cell would have had per pair.
                step = (count + static_cast<std::uint32_t>(config.max_bucket) - 1) /
                       static_cast<std::uint32_t>(config.max_bucket);
                begin = first + static_cast<std::uint32_t>((r * 31 + i) % step);
                weight *= static_cast<float>(step);
              }
              // alpha = alpha_s - alpha_m, in fine steps; shifted by half a turn so that bin 0
              // starts at -pi as the peak's angle below expects.
              const int shift = alpha_s + steps + half;
              for (std::uint32_t q = begin; q < first + count; q += step) {
                const PpfModel::Entry e = model.entries[q];
                int a = shift - e.alpha;
                if (a >= steps) a -= steps;
                if (a >= steps) a -= steps;
                const std::size_t cell = e.cell + (static_cast<std::uint32_t>(a) >> bin_shift);
                if (stamp[cell] == pair_id) continue;
                stamp[cell] = pair_id;
                acc[cell] += weight;
              }
            }
          }
          // The strongest peaks of this reference point (Drost: one; more keep the right pose when
          // a mirrored one wins the first place on a flat face).
          float first = 0;
          for (int peak = 0; peak < std::max(1, config.peaks_per_reference); ++peak) {
            const auto best = std::max_element(acc.begin(), acc.end());
            if (*best < 3 || (peak > 0 && *best < config.peak_ratio * first)) break;
            if (peak == 0) first = *best;
            const std::size_t cell = static_cast<std::size_t>(best - acc.begin());
            const std::size_t mr = cell / static_cast<std::size_t>(bins);
            const int ab = static_cast<int>(cell % static_cast<std::size_t>(bins));
            const double alpha = -kTwoPi / 2 + (ab + 0.5) * astep;
            // s_i = Ts^-1 Rx(alpha) Tm m_i  (Drost et al. eq. 2).
            const Eigen::Isometry3d pose = Ts.inverse() *
                                           Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()) *
                                           model.to_local[mr];
            peaks_of[ri].push_back({pose, static_cast<int>(std::lround(*best))});
            for (int d = -1; d <= 1; ++d)  // suppress the peak and its neighbouring angles
              acc[mr * static_cast<std::size_t>(bins) +
                  static_cast<std::size_t>((ab + d + bins) % bins)] = 0;
          }
        }
      });
  std::vector<Vote> votes;
  for (auto& p : peaks_of) votes.insert(votes.end(), p.begin(), p.end());

  // Pose clustering: greedy, best first; a cluster's pose is its best member's.
  std::stable_sort(votes.begin(), votes.end(),
                   [](const Vote& a, const Vote& b) { return a.votes > b.votes; });
  const double tmax = config.cluster_translation_fraction * model.diameter;
  const double rmax = config.cluster_rotation_deg * kTwoPi / 360.0;
  for (const auto& v : votes) {
    bool merged = false;
    for (auto& h : out) {
      if ((h.T_init.translation() - v.pose.translation()).norm() < tmax &&
          Eigen::AngleAxisd(h.T_init.linear().transpose() * v.pose.linear()).angle() < rmax) {
        h.votes += v.votes;
        merged = true;
        break;
      }
    }
    if (!merged) out.push_back({v.pose, v.votes});
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Hypothesis& a, const Hypothesis& b) { return a.votes > b.votes; });
  if (out.size() > static_cast<std::size_t>(std::max(0, config.max_hypotheses)))
    out.resize(static_cast<std::size_t>(std::max(0, config.max_hypotheses)));
  return out;
}

}  // namespace binpick
