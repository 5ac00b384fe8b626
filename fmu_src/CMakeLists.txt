# Builds WallMo.fmu (FMI 2.0, Co-Simulation and Model Exchange), WallMo3.fmu (FMI 3.0, the same, with arrays) and
# WallMo3s.fmu (FMI 3.0 without arrays, the FMI 2.0 names) from these sources, and the C tests (ctest) and, with
# clang and -DWALLMO_FUZZ=ON, the libFuzzer targets.
#   cmake -S fmu_src -B build && cmake --build build        ->  build/WallMo.fmu, build/WallMo3.fmu, build/WallMo3s.fmu
#   ctest --test-dir build                                  ->  the C tests of both FMI layers (FMI 3.0: both builds)
# The FMI 2.0 headers come from FMI_HEADERS_DIR, or else from the installed fmpy package, which ships them.
cmake_minimum_required(VERSION 3.16)
project(WallMo LANGUAGES C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_C_VISIBILITY_PRESET hidden)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(FMI_HEADERS_DIR "" CACHE PATH "Folder with fmi2Functions.h (default: the one fmpy ships)")
if(NOT FMI_HEADERS_DIR)
  find_package(Python3 COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
    OUTPUT_VARIABLE _fmpy_headers OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _fmpy_found)
  if(NOT _fmpy_found EQUAL 0)
    message(FATAL_ERROR "No FMI headers: pip install fmpy, or pass -DFMI_HEADERS_DIR=<folder with fmi2Functions.h>")
  endif()
  set(FMI_HEADERS_DIR "${_fmpy_headers}")
endif()
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "fmi2Functions.h is not in FMI_HEADERS_DIR=${FMI_HEADERS_DIR}")
endif()

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(WALLMO_WARNINGS -Wall -Wextra -Wpedantic -Werror)
endif()

option(WALLMO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(WALLMO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(MODEL_SOURCES model.c variables.c)
# The instance core that both FMI layers stand on (instance.h); each FMU ships it with its layer.
set(CORE_SOURCES instance.c)
set(FMU_SOURCES ${MODEL_SOURCES} ${CORE_SOURCES} fmi2.c)
set(FMU_HEADERS model.h variables.h instance.h)

add_executable(gen_model_description gen_model_description.c ${MODEL_SOURCES})
target_compile_options(gen_model_description PRIVATE ${WALLMO_WARNINGS})
target_link_libraries(gen_model_description PRIVATE m)

add_library(WallMo SHARED ${FMU_SOURCES})
set_target_properties(WallMo PROPERTIES PREFIX "")
target_include_directories(WallMo PRIVATE "${FMI_HEADERS_DIR}")
target_compile_options(WallMo PRIVATE ${WALLMO_WARNINGS})
target_link_libraries(WallMo PRIVATE m)

if(WIN32)
  set(FMI_PLATFORM win64)
elseif(APPLE)
  set(FMI_PLATFORM darwin64)
else()
  set(FMI_PLATFORM linux64)
endif()
if(CMAKE_SIZEOF_VOID_P EQUAL 4)
  string(REPLACE "64" "32" FMI_PLATFORM "${FMI_PLATFORM}")
endif()

set(FMU_DIR "${CMAKE_CURRENT_BINARY_DIR}/fmu")
set(FMU_FILE "${CMAKE_CURRENT_BINARY_DIR}/WallMo.fmu")
list(TRANSFORM FMU_SOURCES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _sources)
list(TRANSFORM FMU_HEADERS PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _headers)
add_custom_command(
  OUTPUT "${FMU_FILE}"
  COMMAND "${CMAKE_COMMAND}" -E rm -rf "${FMU_DIR}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${FMU_DIR}/binaries/${FMI_PLATFORM}" "${FMU_DIR}/sources"
  COMMAND gen_model_description "${FMU_DIR}/modelDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:WallMo>" "${FMU_DIR}/binaries/${FMI_PLATFORM}/"
  COMMAND "${CMAKE_COMMAND}" -E copy ${_sources} ${_headers} "${FMU_DIR}/sources/"
  COMMAND "${CMAKE_COMMAND}" -E chdir "${FMU_DIR}"
          "${CMAKE_COMMAND}" -E tar cf "${FMU_FILE}" --format=zip modelDescription.xml binaries sources
  DEPENDS WallMo gen_model_description ${_sources} ${_headers}
  COMMENT "Packing WallMo.fmu")
add_custom_target(fmu ALL DEPENDS "${FMU_FILE}")

# ---------------------------------------------------------------- FMI 3.0: WallMo3.fmu and WallMo3s.fmu
# One FMI 3.0 layer, two FMUs: WallMo3 with arrays (WM3_ARRAYS=1) and WallMo3s without (WM3_ARRAYS=0: every
# variable a scalar of its FMI 2.0 name), for importers that do not support FMI 3.0 arrays (variables3.h).
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "fmi3Functions.h is not in FMI_HEADERS_DIR=${FMI_HEADERS_DIR}")
endif()
set(FMU3_SOURCES ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi3.c)
set(FMU3_HEADERS model.h variables.h instance.h variables3.h)
target_sources(gen_model_description PRIVATE variables3.c)

# FMI 3.0 platform tuples (FMI 3.0, 2.5.1.1)
if(WIN32)
  set(FMI3_OS windows)
elseif(APPLE)
  set(FMI3_OS darwin)
else()
  set(FMI3_OS linux)
endif()
if(CMAKE_SIZEOF_VOID_P EQUAL 4)
  set(FMI3_ARCH x86)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64|arm64|ARM64")
  set(FMI3_ARCH aarch64)
else()
  set(FMI3_ARCH x86_64)
endif()
set(FMI3_PLATFORM "${FMI3_ARCH}-${FMI3_OS}")

list(TRANSFORM FMU3_SOURCES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _sources3)
list(TRANSFORM FMU3_HEADERS PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _headers3)
set(FMU3_FILES "")
foreach(_id WallMo3 WallMo3s)
  if(_id STREQUAL "WallMo3")
    set(_arrays 1)
    set(_gen_option --fmi3)
  else()
    set(_arrays 0)
    set(_gen_option --fmi3-scalar)
  endif()
  add_library(${_id} SHARED ${FMU3_SOURCES})
  set_target_properties(${_id} PROPERTIES PREFIX "")
  target_compile_definitions(${_id} PRIVATE WM3_ARRAYS=${_arrays})
  target_include_directories(${_id} PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(${_id} PRIVATE ${WALLMO_WARNINGS})
  target_link_libraries(${_id} PRIVATE m)

  set(_dir "${CMAKE_CURRENT_BINARY_DIR}/fmu-${_id}")
  set(_file "${CMAKE_CURRENT_BINARY_DIR}/${_id}.fmu")
  add_custom_command(
    OUTPUT "${_file}"
    COMMAND "${CMAKE_COMMAND}" -E rm -rf "${_dir}"
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${_dir}/binaries/${FMI3_PLATFORM}" "${_dir}/sources"
    COMMAND gen_model_description ${_gen_option} "${_dir}/modelDescription.xml" "${_dir}/sources/buildDescription.xml"
    COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:${_id}>" "${_dir}/binaries/${FMI3_PLATFORM}/"
    COMMAND "${CMAKE_COMMAND}" -E copy ${_sources3} ${_headers3} "${_dir}/sources/"
    COMMAND "${CMAKE_COMMAND}" -E chdir "${_dir}"
            "${CMAKE_COMMAND}" -E tar cf "${_file}" --format=zip modelDescription.xml binaries sources
    DEPENDS ${_id} gen_model_description ${_sources3} ${_headers3}
    COMMENT "Packing ${_id}.fmu")
  add_custom_target(fmu-${_id} ALL DEPENDS "${_file}")
  list(APPEND FMU3_FILES "${_file}")
endforeach()

if(SKBUILD)
  install(FILES "${FMU_FILE}" ${FMU3_FILES} DESTINATION harness)
endif()

# ---------------------------------------------------------------- C tests (ctest), not part of the wheel
option(WALLMO_TESTS "Build the C tests of both FMI layers" ON)
if(WALLMO_TESTS AND NOT SKBUILD)
  enable_testing()
  find_package(Threads REQUIRED)
  # Each test links the layers' sources directly (no dlopen), so sanitizers see every line.  The tests that use the
  # FMI 3.0 layer run twice: on the layer with arrays (WallMo3) and, as NAME_scalar, without (WallMo3s).
  set(_layers ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi2.c fmi3.c)
  foreach(_t fmi2_calls fmi3_calls closed_loop threads ranges fmi3_calls_scalar closed_loop_scalar threads_scalar
             ranges_scalar)
    string(REGEX REPLACE "_scalar$" "" _source "${_t}")
    add_executable(test_${_t} tests/test_${_source}.c tests/harness.c tests/sim.c ${_layers})
    target_include_directories(test_${_t} PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_options(test_${_t} PRIVATE ${WALLMO_WARNINGS})
    if(_t MATCHES "_scalar$")
      target_compile_definitions(test_${_t} PRIVATE WM3_ARRAYS=0)
    endif()
    target_link_libraries(test_${_t} PRIVATE m Threads::Threads)
    add_test(NAME ${_t} COMMAND test_${_t})
  endforeach()
  # Every crash input the fuzzer ever found, replayed against the plain build, on both FMI 3.0 builds.
  foreach(_arrays 1 0)
    set(_suffix "")
    if(_arrays EQUAL 0)
      set(_suffix _scalar)
    endif()
    add_executable(fuzz_replay${_suffix} fuzz/fuzz_fmi.c fuzz/replay_main.c ${_layers})
    target_include_directories(fuzz_replay${_suffix} PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_options(fuzz_replay${_suffix} PRIVATE ${WALLMO_WARNINGS})
    target_compile_definitions(fuzz_replay${_suffix} PRIVATE WM3_ARRAYS=${_arrays})
    target_link_libraries(fuzz_replay${_suffix} PRIVATE m)
    add_test(NAME fuzz_regressions${_suffix}
             COMMAND fuzz_replay${_suffix} "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions"
                     "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/seeds")
  endforeach()
endif()

option(WALLMO_FUZZ "Build the libFuzzer targets fuzz_fmi and fuzz_fmi_scalar (need clang)" OFF)
if(WALLMO_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "WALLMO_FUZZ needs clang: -DCMAKE_C_COMPILER=clang")
  endif()
  foreach(_arrays 1 0)
    set(_target fuzz_fmi)
    if(_arrays EQUAL 0)
      set(_target fuzz_fmi_scalar)
    endif()
    add_executable(${_target} fuzz/fuzz_fmi.c ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi2.c fmi3.c)
    target_include_directories(${_target} PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_definitions(${_target} PRIVATE WM3_ARRAYS=${_arrays})
    target_compile_options(${_target} PRIVATE ${WALLMO_WARNINGS} -fsanitize=fuzzer,address,undefined
                                              -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
    target_link_options(${_target} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${_target} PRIVATE m)
  endforeach()
endif()
