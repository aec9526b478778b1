#pragma once
/// \file status.hpp
/// The cell's status as /status serves it: JSON of a CellStatus snapshot (Cell::statusJson), and
/// the names of pick outcomes (those of the states: toString(CellState) in cell.hpp).

#include <string>

#include "cell/cell.hpp"

namespace binpick {

/// "pending", "placed", "failed" or "rejected".
const char* toString(PickOutcome outcome);

/// The JSON of /status: version, state and reason, the robot, the last frame (stage times), the
/// last detections, the last pick, the counters and the mean cycle time.
std::string statusJson(const CellStatus& status);

}  // namespace binpick
