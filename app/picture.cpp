#include "app/picture.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "core/file_write.hpp"
#include "core/pose.hpp"
#include "stages/verify.hpp"

namespace binpick {

namespace {

/// Maps a camera-frame point to picture pixels (false when it falls outside).
using Projector = std::function<bool(const Eigen::Vector3d&, cv::Point2d&)>;

cv::Scalar colourFor(std::size_t i) {
  // Well separated hues (golden-angle steps on OpenCV's 0-180 hue circle), BGR.
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<double>((i * 69) % 180), 230, 255));
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const auto c = bgr.at<cv::Vec3b>(0, 0);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

/// Outlines where the posed model's points fall: the silhouette of their dots, closed and drawn
/// as a contour, so the part's own depth shading stays visible inside it.
void drawModel(cv::Mat& img, const Model& model, const Detection& d, const Projector& project,
               const cv::Scalar& colour, int thickness, int radius) {
  cv::Mat mask = cv::Mat::zeros(img.size(), CV_8U);
  for (const auto& p : *model.verify_points) {
    cv::Point2d px;
    if (project(d.T_cam_obj * p.getVector3fMap().cast<double>(), px))
      cv::circle(mask, px, radius, cv::Scalar(255), cv::FILLED);
  }
  const int k = 2 * radius + 1;
  cv::morphologyEx(mask, mask, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  cv::drawContours(img, contours, -1, colour, thickness, cv::LINE_AA);
}

/// Labels placed so far: a new one moves until it covers none of them.
class LabelLayout {
 public:
  /// Draws `text` at `at`, or at the nearest free place around it (then with a leader line).
  void place(cv::Mat& img, const std::string& text, cv::Point2d at, const cv::Scalar& colour) {
    const double scale = std::max(0.5, img.cols / 1400.0);
    int base = 0;
    const cv::Size sz = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 2, &base);
    const auto boxAt = [&](cv::Point2d c) {
      cv::Point org(static_cast<int>(c.x) - sz.width / 2, static_cast<int>(c.y) + sz.height / 2);
      org.x = std::clamp(org.x, 2, std::max(2, img.cols - sz.width - 2));
      org.y = std::clamp(org.y, sz.height + 2, std::max(sz.height + 2, img.rows - 4));
      return cv::Rect(org + cv::Point(-3, -sz.height - 3),
                      cv::Size(sz.width + 6, sz.height + base + 6));
    };
    const auto free = [&](const cv::Rect& r) {
      return std::none_of(placed_.begin(), placed_.end(),
                          [&](const cv::Rect& o) { return (r & o).area() > 0; });
    };
    cv::Rect box = boxAt(at);
    bool moved = false;
    // Rings of candidate places around the anchor, nearest first.
    const double step = sz.height + base + 8;
    for (int ring = 1; ring <= 8 && !free(box); ++ring)
      for (int a = 0; a < 8; ++a) {
        const double t = a * kPi / 4 + (ring % 2) * kPi / 8;
        const cv::Rect r =
            boxAt(at + cv::Point2d(std::cos(t) * (sz.width / 2.0 + step * ring) * 0.8,
                                   std::sin(t) * step * ring));
        if (free(r)) {
          box = r;
          moved = true;
          break;
        }
      }
    if (moved) {
      const cv::Point2d to(std::clamp(at.x, double(box.x), double(box.x + box.width)),
                           std::clamp(at.y, double(box.y), double(box.y + box.height)));
      cv::line(img, at, to, colour, 1, cv::LINE_AA);
    }
    cv::rectangle(img, box, cv::Scalar(0, 0, 0), cv::FILLED);
    cv::putText(img, text, cv::Point(box.x + 3, box.y + 3 + sz.height), cv::FONT_HERSHEY_SIMPLEX,
                scale, colour, 2, cv::LINE_AA);
    placed_.push_back(box);
  }

 private:
  std::vector<cv::Rect> placed_;
};

/// The chosen grasp (the cups' rims, or the two fingers' feet) and, at each detection with no
/// feasible grasp, a cross and its reason.
void drawGrasps(cv::Mat& img, LabelLayout& labels, const Projector& project, const Model& model,
                const LocalizeResult& result, const PictureOptions& o) {
  const cv::Scalar yellow(0, 255, 255), red(80, 80, 255);
  const GraspPlan& plan = *o.plan;
  // the highlighted detection's grasp (the pick sent), else the plan's choice
  const GraspCandidate* pick = plan.chosen() >= 0 ? &plan.candidates.front() : nullptr;
  if (o.highlight >= 0) {
    pick = nullptr;
    for (const GraspCandidate& c : plan.candidates)
      if (c.feasible() && c.detection == o.highlight) {
        pick = &c;
        break;
      }
  }
  if (pick) {
    const GraspCandidate& c = *pick;
    const GraspConfig& g = (*o.grasps)[static_cast<std::size_t>(c.grasp)];
    const GripperConfig* tool = nullptr;
    for (const GripperConfig& t : o.grippers->grippers)
      if (t.name == g.gripper) tool = &t;
    std::vector<std::vector<Eigen::Vector3d>> outlines;
    if (tool && tool->kind == "vacuum") {
      for (const Eigen::Vector2d& at : cupCentres(*tool)) {  // each cup's rim
        std::vector<Eigen::Vector3d> rim;
        for (int k = 0; k <= 32; ++k) {
          const double a = 2 * kPi * k / 32, r = tool->cup_diameter_mm / 2;
          rim.emplace_back(at.x() + r * std::cos(a), at.y() + r * std::sin(a), 0);
        }
        outlines.push_back(rim);
      }
    } else if (tool) {
      const double at = g.width_mm / 2 + tool->finger_thickness_mm / 2, hx = tool->finger_thickness_mm / 2,
                   hy = tool->finger_width_mm / 2;
      for (const double side : {-1.0, 1.0})
        outlines.push_back({{side * at - hx, -hy, 0}, {side * at + hx, -hy, 0}, {side * at + hx, hy, 0},
                            {side * at - hx, hy, 0}, {side * at - hx, -hy, 0}});
    }
    for (const auto& outline : outlines) {
      std::vector<cv::Point> px;
      for (const Eigen::Vector3d& q : outline) {
        cv::Point2d p;
        if (project(c.T_cam_tcp * q, p)) px.emplace_back(cvRound(p.x), cvRound(p.y));
      }
      if (px.size() >= 2) cv::polylines(img, px, false, yellow, 2, cv::LINE_AA);
    }
  }
  std::vector<bool> has(result.detections.size(), false), shown(result.detections.size(), false);
  for (const GraspCandidate& c : plan.candidates)
    if (c.feasible() && static_cast<std::size_t>(c.detection) < has.size()) has[static_cast<std::size_t>(c.detection)] = true;
  for (const GraspCandidate& c : plan.candidates) {
    const auto d = static_cast<std::size_t>(c.detection);
    if (d >= has.size() || has[d] || shown[d]) continue;
    shown[d] = true;
    cv::Point2d p;
    if (!project(result.detections[d].T_cam_obj * model.centroid, p)) continue;
    const int s = std::max(6, img.cols / 80);
    cv::line(img, p + cv::Point2d(-s, -s), p + cv::Point2d(s, s), red, 2, cv::LINE_AA);
    cv::line(img, p + cv::Point2d(-s, s), p + cv::Point2d(s, -s), red, 2, cv::LINE_AA);
    labels.place(img, "#" + std::to_string(d + 1) + " " + c.refusal, p + cv::Point2d(0, 2.0 * s), red);
  }
}

cv::Mat renderPicture(const Cloud& scene, const std::optional<Intrinsics>& given,
                      const Model& model, const LocalizeResult& result,
                      const PictureOptions& options) {
  std::optional<Intrinsics> k = given;
  if (!k && scene.isOrganized()) k = estimateIntrinsics(scene);
  if (k && (k->width != static_cast<int>(scene.width) || k->height != static_cast<int>(scene.height)))
    k.reset();

  cv::Mat img;
  Projector project;
  double zmin = INFINITY, zmax = -INFINITY;
  for (const auto& p : scene)
    if (pcl::isFinite(p)) {
      zmin = std::min<double>(zmin, p.z);
      zmax = std::max<double>(zmax, p.z);
    }
  if (!(zmax > zmin)) zmax = zmin + 1.0;
  auto shade = [&](double z) {  // near is bright
    const double t = std::clamp((z - zmin) / (zmax - zmin), 0.0, 1.0);
    return static_cast<unsigned char>(235.0 - 180.0 * t);
  };

  if (k) {
    const double s = std::min(1.0, static_cast<double>(options.max_width) / k->width);
    cv::Mat depth(k->height, k->width, CV_8UC3, cv::Scalar(40, 25, 25));
    for (int v = 0; v < k->height; ++v)
      for (int u = 0; u < k->width; ++u) {
        const auto& p = scene.at(u, v);
        if (pcl::isFinite(p)) depth.at<cv::Vec3b>(v, u) = cv::Vec3b::all(shade(p.z));
      }
    cv::resize(depth, img, cv::Size(), s, s, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    const Intrinsics kk = *k;
    project = [kk, s, w = img.cols, h = img.rows](const Eigen::Vector3d& p, cv::Point2d& px) {
      if (p.z() <= 0) return false;
      px = {(kk.fx * p.x() / p.z() + kk.cx + 0.5) * s - 0.5, (kk.fy * p.y() / p.z() + kk.cy + 0.5) * s - 0.5};
      return px.x >= 0 && px.y >= 0 && px.x < w && px.y < h;
    };
  } else {
    // Top-down projection onto the camera's x-y plane, nearest point wins.
    Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
    for (const auto& p : scene)
      if (pcl::isFinite(p)) {
        lo = lo.cwiseMin(Eigen::Vector2d(p.x, p.y));
        hi = hi.cwiseMax(Eigen::Vector2d(p.x, p.y));
      }
    if (!(hi.x() > lo.x()) || !(hi.y() > lo.y())) { lo = {-1, -1}; hi = {1, 1}; }
    const int w = options.max_width;
    const double s = w / (hi.x() - lo.x());
    const int h = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) * s)));
    img = cv::Mat(h, w, CV_8UC3, cv::Scalar(40, 25, 25));
    cv::Mat zbuf(h, w, CV_64F, cv::Scalar(INFINITY));
    for (const auto& p : scene) {
      if (!pcl::isFinite(p)) continue;
      const int u = std::min(w - 1, static_cast<int>((p.x - lo.x()) * s));
      const int v = std::min(h - 1, static_cast<int>((p.y - lo.y()) * s));
      if (p.z < zbuf.at<double>(v, u)) {
        zbuf.at<double>(v, u) = p.z;
        img.at<cv::Vec3b>(v, u) = cv::Vec3b::all(shade(p.z));
      }
    }
    project = [lo, s, w, h](const Eigen::Vector3d& p, cv::Point2d& px) {
      px = {(p.x() - lo.x()) * s, (p.y() - lo.y()) * s};
      return px.x >= 0 && px.y >= 0 && px.x < w && px.y < h;
    };
  }

  const int radius = std::max(1, img.cols / 500);
  const int line = std::max(1, img.cols / 600);
  if (options.draw_rejected)
    for (const auto& d : result.rejected)
      drawModel(img, model, d, project, cv::Scalar(95, 95, 95), 1, radius);
  for (std::size_t i = 0; i < result.detections.size(); ++i)
    drawModel(img, model, result.detections[i], project, colourFor(i), 2 * line, radius);
  LabelLayout labels;
  char summary[160];
  std::snprintf(summary, sizeof summary, "%s  %zu found, %zu rejected, %.0f ms",
                options.title.c_str(), result.detections.size(), result.rejected.size(),
                result.wall_ms > 0 ? result.wall_ms : result.total_ms());
  labels.place(img, summary, cv::Point2d(img.cols / 2.0, 18), cv::Scalar(255, 255, 255));
  // The chosen part's label first: it keeps its place.
  std::vector<std::size_t> order(result.detections.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  if (options.highlight >= 0 && static_cast<std::size_t>(options.highlight) < order.size())
    std::rotate(order.begin(), order.begin() + options.highlight,
                order.begin() + options.highlight + 1);
  for (const std::size_t i : order) {
    const auto& d = result.detections[i];
    cv::Point2d c;
    if (!project(d.T_cam_obj * model.centroid, c)) continue;
    char text[64];
    const bool chosen = static_cast<int>(i) == options.highlight;
    std::snprintf(text, sizeof text, "%s#%zu %.2f", chosen ? "PICK " : "", i + 1, d.score);
    if (chosen)
      cv::circle(img, c, std::max(12, img.cols / 25), cv::Scalar(0, 255, 255), 3, cv::LINE_AA);
    labels.place(img, text, c, chosen ? cv::Scalar(0, 255, 255) : colourFor(i));
  }
  if (options.plan && options.grasps && options.grippers) drawGrasps(img, labels, project, model, result, options);
  if (result.detections.empty())
    labels.place(img, "no detections: " + result.reason,
                 cv::Point2d(img.cols / 2.0, img.rows / 2.0), cv::Scalar(80, 80, 255));
  return img;
}

}  // namespace

void writeDetectionPicture(const std::string& path, const Cloud& scene,
                           const std::optional<Intrinsics>& intrinsics, const Model& model,
                           const LocalizeResult& result, const PictureOptions& options) {
  const cv::Mat img = renderPicture(scene, intrinsics, model, result, options);
  writeImage(path, img);
}

void writeImage(const std::filesystem::path& path, const cv::Mat& img) {
  std::string ext = path.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  const auto fail = [&](const std::string& why) {
    throw std::runtime_error("cannot write '" + path.string() + "': " + why);
  };
  if (ext.empty()) fail("the name has no extension to choose the image format by (e.g. .png)");
  std::vector<unsigned char> bytes;
  try {
    if (!cv::haveImageWriter("x" + ext))
      fail("no image format has the extension '" + ext + "' (e.g. .png)");
    if (!cv::imencode(ext, img, bytes)) fail("the image could not be encoded as " + ext);
  } catch (const cv::Exception& e) {
    fail("the image could not be encoded as " + ext + " (" + e.what() + ")");
  }
  writeFileWhole(path, std::string(bytes.begin(), bytes.end()));
}

std::vector<unsigned char> encodeDetectionPicture(const Cloud& scene,
                                                  const std::optional<Intrinsics>& intrinsics,
                                                  const Model& model, const LocalizeResult& result,
                                                  const PictureOptions& options) {
  const cv::Mat img = renderPicture(scene, intrinsics, model, result, options);
  std::vector<unsigned char> png;
  // Fast compression: the page reloads it every second.
  if (!cv::imencode(".png", img, png, {cv::IMWRITE_PNG_COMPRESSION, 1}))
    throw std::runtime_error("could not encode PNG");
  return png;
}

}  // namespace binpick
