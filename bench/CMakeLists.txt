# Benchmarks print numbers; they never fail on timing. `posecast bench ...` is the user-facing
# entry point; workloads live in the core so the tool and these targets share them.
