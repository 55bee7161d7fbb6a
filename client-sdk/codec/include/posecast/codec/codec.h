// The pose stream codec (docs/stream-format.md). One Encoder per (subscriber, unit) on the
// server, one Decoder per unit on the client. Both share an immutable StreamLayout: the
// per-joint bit widths and the fixed (not streamed) parts of the pose, derived once per rig and
// format from a CodecRig and an error budget, and sent to the client once (serialize_layout).
//
// Frames are key frames (self-contained) or deltas against the last frame actually written to
// that subscriber. The encoder keeps two references: the committed one (what the client has)
// and the candidate of the last encode; the server calls commit() once the frame was really
// written. Encoding again before commit replaces the candidate (latest wins), still against the
// committed reference. Encoder and decoder hold the same integer state, so the decoder's
// reconstruction is bit-identical to the encoder's reference: there is no drift.
// Errors are values: encode and decode return a Status and change nothing on error.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "posecast/codec/pose_math.h"

namespace posecast::codec {

inline constexpr std::uint8_t kJointTranslationAnimated = 1;  // some clip animates the local translation
inline constexpr std::uint8_t kJointScaleAnimated = 2;        // some clip animates the local scale
inline constexpr std::uint8_t kJointRotationStatic = 4;       // no clip animates the local rotation (LOCAL omits it)

// What the codec knows about a rig (the server builds it from a BakedRig: make_codec_rig).
struct CodecRig {
  std::vector<std::uint32_t> parents;  // per joint, kNoParent for a root; parent < child
  std::vector<std::uint8_t> flags;     // per joint, kJoint*Animated
  std::vector<Trs> bind;               // per joint bind-pose local TRS (holds what is not animated)
  float metres_per_unit = 1.0f;        // rig units to metres (glTF: 1; the Fox sample: 0.01)
  std::uint32_t joint_count() const { return static_cast<std::uint32_t>(parents.size()); }
};

enum class Format : std::uint8_t {
  kModel = 0,   // model-space rotation + translation per joint (+ scale where animated)
  kLocal = 1,   // local rotation per joint, translation / scale only where animated
  kMatrix = 2,  // 3x4 float32 skinning matrices, exact
};
const char* format_name(Format f);

inline constexpr float kDefaultModelErrorMm = 0.27f;  // MODEL: a bound (errors do not chain)
inline constexpr float kDefaultLocalErrorMm = 0.55f;  // LOCAL: split over sqrt(chain length)

struct LayoutOptions {
  // Budget of the virtual-vertex error per joint from which bit widths are chosen; 0 picks the
  // format's default (kDefaultModelErrorMm, kDefaultLocalErrorMm), tuned on the Fox so that the
  // error after interpolation stays under p99 0.1 mm and max 1 mm (docs/performance.md).
  float max_error_mm = 0.0f;
  float vertex_distance_m = 0.03f;   // virtual vertices around each joint
  float root_vertex_distance_m = 1.0f;  // ... and around a root joint
  std::uint32_t key_interval = 90;   // a key frame every N frames written (0: only the first)
};

// Per joint quantization. Present components per format: see stream-format.md §Layout.
struct JointLayout {
  std::uint32_t rotation_qmax = 0;    // smallest-three components are integers in ±qmax for ±kRotationRange
  std::uint8_t rotation_bits = 0;     // width of a raw rotation component (bit length of 2 * qmax; derived)
  std::int8_t translation_exp = 0;    // translation step = 2^translation_exp rig units
  std::int8_t scale_exp = 0;          // scale step = 2^scale_exp
  std::uint8_t streams = 0;           // kStream* bits: which components are on the wire
};
inline constexpr std::uint8_t kStreamRotation = 1;
inline constexpr std::uint8_t kStreamTranslation = 2;
inline constexpr std::uint8_t kStreamScale = 4;
inline constexpr float kRotationRange = 0.9f;  // smallest-three components are quantized in ±0.9

struct StreamLayout {
  Format format = Format::kLocal;
  std::uint32_t key_interval = 90;
  float metres_per_unit = 1.0f;
  std::vector<std::uint32_t> parents;
  std::vector<JointLayout> joints;
  // Per joint values of what is not streamed, and the base of key-frame translations / scales:
  // LOCAL: the bind local TRS; MODEL: the bind model-space TRS. Unused for MATRIX.
  std::vector<Trs> fixed;
  // Encoder only (not in the layout blob): the metric's virtual vertex distances, in metres.
  float vertex_distance_m = 0.03f;
  float root_vertex_distance_m = 1.0f;
  std::uint32_t joint_count() const { return static_cast<std::uint32_t>(parents.size()); }
};

struct Status {
  std::string message;  // empty on success
  bool ok() const { return message.empty(); }
  static Status error(std::string m) { return Status{std::move(m)}; }
};

// Validates the rig (parents, finite values) and derives bit widths from the budget.
Status make_layout(const CodecRig& rig, Format format, const LayoutOptions& options, StreamLayout& out);
// Layout blob: the client receives it once per (rig, format) (stream-format.md §Layout blob).
std::vector<std::uint8_t> serialize_layout(const StreamLayout& layout);
Status parse_layout(std::span<const std::uint8_t> bytes, StreamLayout& out);

// One unit's pose at one tick as the server has it. LOCAL reads `local`; MODEL reads `model`
// (model-space matrices, e.g. World::model_pose); MATRIX reads `skinning`.
struct PoseInput {
  std::span<const Trs> local;
  std::span<const Mat34> model;
  std::span<const Mat34> skinning;
};

// What a decoder yields. MODEL and LOCAL: `model` (model-space TRS per joint; LOCAL also fills
// `local`). MATRIX: `skinning`.
struct DecodedPose {
  std::uint64_t tick = 0;
  std::vector<Trs> model;
  std::vector<Trs> local;
  std::vector<Mat34> skinning;
};

// Integer reference state of one unit's stream (shared exactly by encoder and decoder).
struct StreamState {
  bool valid = false;                  // a frame has been written since the last reset
  std::uint64_t tick = 0;              // tick of the reference frame
  std::uint64_t prev_tick = 0;         // tick of the frame before it (for the velocity)
  bool has_prev = false;               // prev_* hold a frame of the same key run
  std::uint32_t frames_since_key = 0;  // frames written after the last key frame
  std::vector<std::uint8_t> rot_index; // per joint: the dropped (largest) quaternion component
  std::vector<std::int64_t> value;     // per joint 9 components: rotation 3, translation 3, scale 3
  std::vector<std::int64_t> prev;      // the same one frame earlier (valid where prev_ok)
  std::vector<std::uint8_t> prev_ok;   // per joint: prev rotation has the same rot_index
  std::vector<std::uint32_t> sum;      // per component: adaptive Rice state, sum of magnitudes
  std::vector<std::uint32_t> count;    // per component: adaptive Rice state, sample count
  std::vector<std::uint16_t> probs;    // range coder probabilities of delta residuals (stream-format.md §5.4)
  std::vector<std::uint8_t> last_sign; // per component: sign of its last coded residual (0 zero, 1 +, 2 -)
};

// Per-call scratch of an encoder or decoder, kept so that steady-state frames do not allocate.
struct CodecScratch {
  std::vector<std::uint8_t> index;      // rotation indices of the frame
  std::vector<std::int64_t> value;      // the frame's quantized components
  std::vector<std::uint64_t> key_t, key_s;  // key frame translation / scale residuals
  std::vector<std::uint32_t> rekey;     // re-keyed joints
  std::vector<std::uint8_t> flags;      // per joint: re-keyed (decoder)
};

struct EncodeInfo {
  bool key = false;       // the frame is a key frame
  std::size_t bits = 0;   // payload bits before byte padding
};

class Encoder {
 public:
  explicit Encoder(std::shared_ptr<const StreamLayout> layout);
  // Encodes the pose at `tick` against the committed reference into `out` (cleared first).
  // Ticks must increase over committed frames. NaN / infinite input is an error.
  Status encode(std::uint64_t tick, const PoseInput& pose, std::vector<std::uint8_t>& out, EncodeInfo* info = nullptr);
  // The last encoded frame was written to the client: it becomes the reference.
  void commit();
  // The next frame is a key frame (e.g. a new subscriber shares this state).
  void force_key() { force_key_ = true; }
  const StreamState& reference() const { return committed_; }
  const StreamLayout& layout() const { return *layout_; }

 private:
  std::shared_ptr<const StreamLayout> layout_;
  StreamState committed_, candidate_;
  bool has_candidate_ = false;
  bool force_key_ = false;
  std::vector<Trs> scratch_;
  std::vector<Trs> true_model_, rec_model_;  // LOCAL closed-loop quantization
  CodecScratch work_;
  // LOCAL noise shaping (shape_rotation): per joint its children whose origins it places, CSR.
  std::vector<std::uint32_t> child_begin_, child_;
  std::vector<float> child_weight_;     // per child entry: joints its origin carries
  std::vector<float> child_st_;         // per child entry: parent scale * child translation (scratch)
  std::vector<float> vertex_distance_;  // per joint, rig units
  void shape_rotation(std::uint32_t joint, std::uint8_t index, const double exact[3], std::int64_t* value, std::uint64_t tick,
                      bool key);
};

class Decoder {
 public:
  explicit Decoder(std::shared_ptr<const StreamLayout> layout);
  // Decodes one frame stamped `tick`. On error nothing changes (state and `out`).
  Status decode(std::uint64_t tick, std::span<const std::uint8_t> bytes, DecodedPose& out);
  const StreamState& reference() const { return state_; }
  const StreamLayout& layout() const { return *layout_; }

 private:
  std::shared_ptr<const StreamLayout> layout_;
  StreamState state_, next_;
  DecodedPose scratch_;
  CodecScratch work_;
};

// Float pose that a StreamState stands for (what the decoder yields): model-space TRS per joint
// for MODEL and LOCAL (LOCAL also `local`). Not used for MATRIX.
void reconstruct(const StreamLayout& layout, const StreamState& state, DecodedPose& out);

}  // namespace posecast::codec
