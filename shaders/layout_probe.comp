#version 450
// Layout probe: one std430 buffer per struct of baked_layout.h. Never dispatched for results; its
// SPIR-V Offset/ArrayStride decorations are compared with C++ offsetof/sizeof
// (tests/unit/vulkan_layout_test.cpp), so GLSL and C++ cannot silently disagree.
#extension GL_GOOGLE_include_directive : require
#include "core/bake/baked_layout.h"

layout(local_size_x = 1) in;

#define PROBE(T, b) layout(std430, binding = b) buffer Probe##T { T probe_##T[]; };
PROBE(BakedJoint, 0)
PROBE(Mat3x4, 1)
PROBE(PoseTransform, 2)
PROBE(BakedClip, 3)
PROBE(BakedTimeGroup, 4)
PROBE(BakedChannel, 5)
PROBE(BakedEvent, 6)
PROBE(BakedParameter, 7)
PROBE(BakedCondition, 8)
PROBE(BakedTransition, 9)
PROBE(BakedRouting, 10)
PROBE(BakedState, 11)
PROBE(BakedMachine, 12)
PROBE(BakedLayer, 13)
PROBE(BakedBlendNode, 14)
PROBE(BakedBlendChild, 15)
PROBE(LayerState, 16)
PROBE(Contributor, 17)
PROBE(LayerPoseRequest, 18)
PROBE(FiredEvent, 19)
layout(std430, binding = 20) buffer ProbeOut { uint probe_out[]; };

void main() {
  // Touch every block so no compiler drops one.
  probe_out[0] = uint(probe_BakedJoint.length() + probe_Mat3x4.length() + probe_PoseTransform.length() +
                      probe_BakedClip.length() + probe_BakedTimeGroup.length() + probe_BakedChannel.length() +
                      probe_BakedEvent.length() + probe_BakedParameter.length() + probe_BakedCondition.length() +
                      probe_BakedTransition.length() + probe_BakedRouting.length() + probe_BakedState.length() +
                      probe_BakedMachine.length() + probe_BakedLayer.length() + probe_BakedBlendNode.length() +
                      probe_BakedBlendChild.length() + probe_LayerState.length() + probe_Contributor.length() +
                      probe_LayerPoseRequest.length() + probe_FiredEvent.length());
}
