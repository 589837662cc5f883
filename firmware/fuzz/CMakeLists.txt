# libFuzzer targets: over the protocol, the frame decoder, the payload codec and
# validator (what message handlers run before applying anything), and COBS; over the
# whole board, the app on the doctest fakes of test/test_app (fuzz_board).
#   cmake -S firmware -B build/fuzz -DAHA_FUZZ=ON -DAHA_SANITIZE=ON -DCMAKE_CXX_COMPILER=clang++
#   python firmware/fuzz/run_fuzz.py --seconds 15      (builds, seeds from the golden vectors, runs)
# -DAHA_FUZZ_COVERAGE=ON adds clang's source-based coverage (bench/fuzz_coverage.py).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "AHA_FUZZ needs clang (configure with CXX=clang++); found ${CMAKE_CXX_COMPILER_ID}")
endif()
option(AHA_FUZZ_COVERAGE "Instrument the fuzz targets for llvm-cov" OFF)

# The sources under test are compiled into each target (not taken from aha_portable) so
# that libFuzzer's coverage instrumentation reaches them. -fsanitize=fuzzer goes on the
# compile and the link lines; ASan and UBSan are always on for fuzzing, whether or not
# AHA_SANITIZE already added them (the flags accumulate; clang drops the vptr check
# under -fno-rtti). UBSan does not recover, so undefined behaviour is a crash.
set(AHA_FUZZ_SANITIZERS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
set(AHA_FUZZ_COVERAGE_FLAGS)
if(AHA_FUZZ_COVERAGE)
  set(AHA_FUZZ_COVERAGE_FLAGS -fprofile-instr-generate -fcoverage-mapping)
endif()
file(GLOB AHA_FUZZ_PROTO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/../lib/proto/src/*.cpp)

set(AHA_FUZZ_PROTO_TARGETS fuzz_frame_decoder fuzz_message_codec fuzz_cobs)
foreach(target ${AHA_FUZZ_PROTO_TARGETS})
  add_executable(${target} ${target}.cpp ${AHA_FUZZ_PROTO_SOURCES})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../lib/proto/src)
  target_compile_options(${target} PRIVATE ${AHA_PORTABLE_FLAGS} ${AHA_FUZZ_SANITIZERS}
                         ${AHA_FUZZ_COVERAGE_FLAGS} -fno-omit-frame-pointer -g)
  target_link_options(${target} PRIVATE ${AHA_FUZZ_SANITIZERS} ${AHA_FUZZ_COVERAGE_FLAGS})
endforeach()

# The board: every portable library, under the embedded rules, instrumented for the
# fuzzer; the harness and the fakes (test code, STL allowed) under the test flags.
add_library(aha_fuzz_portable OBJECT ${AHA_LIB_SOURCES})
target_include_directories(aha_fuzz_portable PUBLIC ${AHA_LIB_DIRS})
target_compile_options(aha_fuzz_portable PRIVATE ${AHA_PORTABLE_FLAGS} -fsanitize=fuzzer-no-link,address,undefined
                       -fno-sanitize-recover=undefined ${AHA_FUZZ_COVERAGE_FLAGS} -fno-omit-frame-pointer -g)
add_executable(fuzz_board fuzz_board.cpp $<TARGET_OBJECTS:aha_fuzz_portable>)
target_include_directories(fuzz_board PRIVATE ${AHA_LIB_DIRS} ${CMAKE_CURRENT_SOURCE_DIR}/../test)
# No RTTI, as the app it calls into (which has no type info to check against).
target_compile_options(fuzz_board PRIVATE ${AHA_TEST_FLAGS} ${AHA_FUZZ_SANITIZERS} -fno-rtti
                       ${AHA_FUZZ_COVERAGE_FLAGS} -fno-omit-frame-pointer -g)
target_link_options(fuzz_board PRIVATE ${AHA_FUZZ_SANITIZERS} ${AHA_FUZZ_COVERAGE_FLAGS})

add_custom_target(fuzzers DEPENDS ${AHA_FUZZ_PROTO_TARGETS} fuzz_board)
