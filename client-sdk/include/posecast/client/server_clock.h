// Server time on the client's clock, so that render time advances smoothly between frames
// instead of jumping when a frame arrives: render time = estimated server now - delay.
//
// Each frame gives a sample offset = server_time - arrival_time. Frames arrive late (network,
// scheduling, latest-wins replacement), never early, so the largest recent offset is the least
// delayed one and the best estimate. The estimate decays by `decay` seconds per second so that
// it follows clock drift or a path that became permanently slower.
#pragma once

namespace posecast::client {

class ServerClock {
 public:
  explicit ServerClock(double decay = 0.002) : decay_(decay) {}
  // A frame stamped `server_time` (tick * tick_seconds) arrived at `local_time` (any monotonic
  // clock, in seconds).
  void observe(double server_time, double local_time);
  bool valid() const { return valid_; }
  // The estimated server time at `local_time` (0 before the first frame). Monotonic: never
  // earlier than a value returned before. Up to the decay, at least the time of any observed
  // frame plus the local time elapsed since it arrived.
  double now(double local_time);
  void reset() { valid_ = false; }

 private:
  double decay_;            // seconds per second by which the offset estimate relaxes
  bool valid_ = false;      // a frame has been observed
  double offset_ = 0;       // estimated server_time - local_time
  double offset_at_ = 0;    // local time of the offset estimate (for the decay)
  double last_ = 0;         // last value returned by now() (monotonic output)
};

}  // namespace posecast::client
