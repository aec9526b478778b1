// The one checked writer (core/file_write.hpp): a regular file whole or untouched, a device or
// pipe written in place and never replaced, and every failure an error naming the file.
#include "core/file_write.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <thread>

using namespace binpick;
namespace fs = std::filesystem;

namespace {
fs::path tmp(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_file_write_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(FileWrite, ReplacesARegularFileWholeKeepingItsPermissions) {
  const auto p = tmp("a.yaml");
  writeFileWhole(p, "first\n");
  fs::permissions(p, fs::perms(0600));
  const std::string binary("\0\1\2 binary\n", 11);
  writeFileWhole(p, binary);
  EXPECT_EQ(read(p), binary);
  EXPECT_EQ(fs::status(p).permissions() & fs::perms::all, fs::perms(0600));
  for (const auto& e : fs::directory_iterator(p.parent_path()))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
}

// A link is written through: the file it names gets the bytes, the link stays a link.
TEST(FileWrite, WritesThroughALink) {
  const auto target = tmp("target.txt"), link = tmp("link.txt");
  writeFileWhole(target, "old");
  fs::remove(link);
  fs::create_symlink(target, link);
  writeFileWhole(link, "new");
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(link)));
  EXPECT_EQ(read(target), "new");
  // a link to a file not there yet: the file is made where it points
  const auto dangling = tmp("dangling.txt");
  fs::remove(dangling);
  fs::remove(tmp("made.txt"));
  fs::create_symlink("made.txt", dangling);
  writeFileWhole(dangling, "made");
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(dangling)));
  EXPECT_EQ(read(tmp("made.txt")), "made");
}

TEST(FileWrite, FailuresNameTheFileAndLeaveTheOldVersion) {
  const auto plain = tmp("plain_file");
  writeFileWhole(plain, "kept");
  // a folder that does not exist, a path through a regular file, a folder as the target
  for (const fs::path& p : {tmp("no_such_dir") / "x.json", plain / "x.json", tmp("")}) {
    const std::string msg = messageOf([&] { writeFileWhole(p, "x"); });
    EXPECT_NE(msg.find("cannot write '" + p.string() + "'"), std::string::npos) << msg;
  }
  EXPECT_EQ(read(plain), "kept");
  if (::geteuid() != 0) {  // root writes into a read-only folder anyway
    const auto dir = tmp("read_only");
    fs::create_directories(dir);
    writeFileWhole(dir / "x.json", "kept");
    fs::permissions(dir, fs::perms(0500));
    const std::string msg = messageOf([&] { writeFileWhole(dir / "x.json", "new"); });
    fs::permissions(dir, fs::perms(0700));
    EXPECT_NE(msg.find((dir / "x.json").string()), std::string::npos) << msg;
    EXPECT_EQ(read(dir / "x.json"), "kept");
  }
}

// A pipe is written in place (a temporary file renamed over it would replace it), so is
// /dev/full, whose ENOSPC shows at the flush: the error names it. The pipe comes first: were
// non-regular targets still renamed over, /dev/full itself (as root) would be replaced.
TEST(FileWrite, DevicesAndPipesAreWrittenInPlaceAndChecked) {
  const auto fifo = tmp("fifo");
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = read(fifo); });
  writeFileWhole(fifo, "through the pipe\n");
  reader.join();
  EXPECT_EQ(got, "through the pipe\n");
  ASSERT_TRUE(fs::is_fifo(fs::symlink_status(fifo)));
  if (!fs::is_character_file("/dev/full")) GTEST_SKIP() << "no /dev/full on this machine";
  const std::string msg = messageOf([] { writeFileWhole("/dev/full", std::string(100000, 'x')); });
  EXPECT_NE(msg.find("cannot write '/dev/full'"), std::string::npos) << msg;
  EXPECT_NE(msg.find(std::strerror(ENOSPC)), std::string::npos) << msg;
  EXPECT_TRUE(fs::is_character_file("/dev/full"));
}
