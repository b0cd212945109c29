// Every fuzz target defines this libFuzzer entry point over one parser. Built with clang and
// GROOMLIGHT_FUZZ=ON it is linked with libFuzzer (fuzz/run.sh); in a normal build with
// replay_main.cpp, which feeds it the seeds and the regression inputs as a test.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
