#include "posecast/client/server_clock.h"

#include <algorithm>

namespace posecast::client {

void ServerClock::observe(double server_time, double local_time) {
  const double sample = server_time - local_time;
  if (!valid_) {
    valid_ = true;
    offset_ = sample;
    offset_at_ = local_time;
    last_ = server_time;
    return;
  }
  const double decayed = offset_ - decay_ * std::max(0.0, local_time - offset_at_);
  offset_ = std::max(decayed, sample);
  offset_at_ = local_time;
}

double ServerClock::now(double local_time) {
  if (!valid_) return 0.0;
  const double decayed = offset_ - decay_ * std::max(0.0, local_time - offset_at_);
  last_ = std::max(last_, local_time + decayed);
  return last_;
}

}  // namespace posecast::client
