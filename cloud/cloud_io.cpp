#include "cloud/cloud_io.hpp"

#include <pcl/common/common.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace binpick {

Units parseUnits(const std::string& s) {
  if (s == "mm") return Units::Millimetres;
  if (s == "m") return Units::Metres;
  throw std::invalid_argument("unknown unit '" + s + "' (expected m or mm)");
}

double toMillimetres(Units u) { return u == Units::Metres ? 1000.0 : 1.0; }

std::vector<std::string> checkExtent(const Cloud& cloud, Units declared, CloudRole role,
                                     const std::string& name) {
  std::vector<std::string> warnings;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
  std::size_t n = 0;
  for (const auto& p : cloud) {
    if (!pcl::isFinite(p)) continue;
    lo = lo.cwiseMin(p.getVector3fMap());
    hi = hi.cwiseMax(p.getVector3fMap());
    ++n;
  }
  if (n == 0) return warnings;
  const double extent_mm = (hi - lo).maxCoeff();
  const double in_unit = extent_mm / toMillimetres(declared);
  const char* unit = declared == Units::Metres ? "m" : "mm";
  const double lo_mm = 5.0;  // nothing binpick picks or sees is smaller
  const double hi_mm = role == CloudRole::Model ? 5000.0 : 50000.0;
  if (extent_mm < lo_mm || extent_mm > hi_mm) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "%s: extent %.4g %s is implausible for a %s declared in %s; was it %s? "
                  "(use --units %s)",
                  name.c_str(), in_unit, unit, role == CloudRole::Model ? "part model" : "scene",
                  unit, declared == Units::Metres ? "millimetres" : "metres",
                  declared == Units::Metres ? "mm" : "m");
    warnings.emplace_back(buf);
  }
  return warnings;
}

CloudPtr loadCloud(const std::filesystem::path& path, Units units, CloudRole role,
                   std::vector<std::string>* warnings) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw std::runtime_error(name + ": no such file");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(name + ": file is empty");
  auto cloud = std::make_shared<Cloud>();
  std::string ext = path.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  int rc = -1;
  if (ext == ".pcd") {
    pcl::PCDReader reader;
    // Check the header first: PCL trusts POINTS/WIDTH x HEIGHT when it reads the data.
    pcl::PCLPointCloud2 header;
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0, type = 0;
    unsigned int data_idx = 0;
    if (reader.readHeader(name, header, origin, orientation, version, type, data_idx) < 0)
      throw std::runtime_error(name + ": not a readable PCD file (bad header)");
    // Every count the header gives is held against the file's size before PCL allocates for
    // it, so a header that lies cannot make it reserve gigabytes.
    const std::uintmax_t size = std::filesystem::file_size(path);
    const std::uintmax_t points = static_cast<std::uintmax_t>(header.width) * header.height;
    const auto lies = [&](std::uintmax_t need, const char* what) {
      return std::runtime_error(name + ": truncated PCD or a header that lies (" +
                                std::to_string(size) + " bytes, the header's " +
                                std::to_string(points) + " points need " + what + " " +
                                std::to_string(need) + ")");
    };
    if (type == 1) {  // binary: the data must be all there
      const auto need = static_cast<std::uintmax_t>(data_idx) + points * header.point_step;
      if (size < need) throw lies(need, "");
    } else if (type == 0) {  // ascii: at least one digit and one separator per field
      const auto need = static_cast<std::uintmax_t>(data_idx) + points * 2 * header.fields.size();
      if (size < need) throw lies(need, "at least");
    } else if (type == 2) {
      // binary_compressed: LZF (Lehmann's liblzf) codes at most 264 bytes in a 3-byte back
      // reference, so the compressed block (its size follows the header) expands at most 88x.
      const auto need = static_cast<std::uintmax_t>(data_idx) + 8 + points * header.point_step / 88;
      if (size < need) throw lies(need, "at least");
    }
    bool has_xyz = false;
    for (const auto& f : header.fields) has_xyz |= f.name == "x";
    if (!has_xyz) throw std::runtime_error(name + ": PCD has no x y z fields");
    try {
      rc = reader.read(name, *cloud);
    } catch (const std::bad_alloc&) {
      throw std::runtime_error(name + ": not enough memory for the " + std::to_string(points) +
                               " points its header gives");
    }
    if (rc >= 0 && type == 0 && cloud->size() != static_cast<std::size_t>(header.width) * header.height)
      throw std::runtime_error(name + ": truncated PCD (fewer points than the header says)");
  } else if (ext == ".ply") {
    rc = pcl::io::loadPLYFile(name, *cloud);
  } else {
    throw std::runtime_error(name + ": unsupported cloud format '" + ext + "' (PCD or PLY)");
  }
  if (rc < 0) throw std::runtime_error(name + ": could not be parsed as " + ext.substr(1));
  if (cloud->empty()) throw std::runtime_error(name + ": cloud has no points");
  const float s = static_cast<float>(toMillimetres(units));
  if (s != 1.0f)
    for (auto& p : *cloud) p.getVector3fMap() *= s;
  if (warnings) {
    auto w = checkExtent(*cloud, units, role, name);
    warnings->insert(warnings->end(), w.begin(), w.end());
  }
  return cloud;
}

void saveCloud(const Cloud& cloud, const std::filesystem::path& path) {
  if (pcl::io::savePCDFileBinaryCompressed(path.string(), cloud) < 0)
    throw std::runtime_error(path.string() + ": could not be written");
}

}  // namespace binpick
