// slerp_series.h — the constants of pose_math.h's slerp series (make_slerp_constants: u_i, v_i
// for i = 1..16, the last scaled by mu) as float literals, shared by C++ and GLSL: the shaders
// read the CPU's exact values instead of computing them with two divisions per term, 64 per
// slerp, on every call (and GPU division is not correctly rounded). Valid C++ and GLSL;
// pose_math.h static_asserts that they equal the computed ones.
#ifndef POSECAST_SLERP_SERIES_H
#define POSECAST_SLERP_SERIES_H

// clang-format off
#define PC_SLERP_U_VALUES                                                                        \
  0.333333343f, 0.100000001f, 0.0476190485f, 0.027777778f, 0.0181818176f, 0.012820513f,          \
  0.00952380989f, 0.0073529412f, 0.00584795326f, 0.00476190494f, 0.00395256933f, 0.00333333341f, \
  0.00284900283f, 0.00246305414f, 0.00215053768f, 0.00363068213f
#define PC_SLERP_V_VALUES                                                                        \
  0.333333343f, 0.400000006f, 0.428571433f, 0.444444448f, 0.454545468f, 0.461538464f,            \
  0.466666669f, 0.470588237f, 0.473684222f, 0.476190478f, 0.478260875f, 0.479999989f,            \
  0.481481493f, 0.482758611f, 0.483870953f, 0.929454625f
// clang-format on

// The series' shorter forms (pose_math.h, slerp_term_count): 4 factors where x - 1 >= the first,
// 8 where >= the second, else 16.
#define PC_SLERP_MIN_XM1_FOR_4_TERMS (-0.09f)
#define PC_SLERP_MIN_XM1_FOR_8_TERMS (-0.37f)

#endif  // POSECAST_SLERP_SERIES_H
