// RoadObstacle21's scenes and subsets (the dataset itself: ro21.cpp), public for the tests.
#pragma once
#include <span>
#include <string_view>

namespace pixood::eval {

// SMIYC datasets/tracks.py DatasetObstacleTrack.
// A frame's scene is its id up to the first '_'. Subsets: all, test, validation, noNight, night, snowstorm.
bool ro21_keeps(std::string_view subset, std::string_view fid);
std::span<const std::string_view> ro21_subsets();

}  // namespace pixood::eval
