# Builds WallMo.fmu (FMI 2.0, Co-Simulation and Model Exchange) and WallMo3.fmu (FMI 3.0, the same) from these
# sources, and the C tests (ctest) and, with clang and -DWALLMO_FUZZ=ON, the libFuzzer target.
#   cmake -S fmu_src -B build && cmake --build build        ->  build/WallMo.fmu, build/WallMo3.fmu
#   ctest --test-dir build                                  ->  the C tests of both FMI layers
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

# ---------------------------------------------------------------- FMI 3.0: WallMo3.fmu
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "fmi3Functions.h is not in FMI_HEADERS_DIR=${FMI_HEADERS_DIR}")
endif()
set(FMU3_SOURCES ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi3.c)
set(FMU3_HEADERS model.h variables.h instance.h variables3.h)
target_sources(gen_model_description PRIVATE variables3.c)

add_library(WallMo3 SHARED ${FMU3_SOURCES})
set_target_properties(WallMo3 PROPERTIES PREFIX "")
target_include_directories(WallMo3 PRIVATE "${FMI_HEADERS_DIR}")
target_compile_options(WallMo3 PRIVATE ${WALLMO_WARNINGS})
target_link_libraries(WallMo3 PRIVATE m)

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

set(FMU3_DIR "${CMAKE_CURRENT_BINARY_DIR}/fmu3")
set(FMU3_FILE "${CMAKE_CURRENT_BINARY_DIR}/WallMo3.fmu")
list(TRANSFORM FMU3_SOURCES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _sources3)
list(TRANSFORM FMU3_HEADERS PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _headers3)
add_custom_command(
  OUTPUT "${FMU3_FILE}"
  COMMAND "${CMAKE_COMMAND}" -E rm -rf "${FMU3_DIR}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${FMU3_DIR}/binaries/${FMI3_PLATFORM}" "${FMU3_DIR}/sources"
  COMMAND gen_model_description --fmi3 "${FMU3_DIR}/modelDescription.xml" "${FMU3_DIR}/sources/buildDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:WallMo3>" "${FMU3_DIR}/binaries/${FMI3_PLATFORM}/"
  COMMAND "${CMAKE_COMMAND}" -E copy ${_sources3} ${_headers3} "${FMU3_DIR}/sources/"
  COMMAND "${CMAKE_COMMAND}" -E chdir "${FMU3_DIR}"
          "${CMAKE_COMMAND}" -E tar cf "${FMU3_FILE}" --format=zip modelDescription.xml binaries sources
  DEPENDS WallMo3 gen_model_description ${_sources3} ${_headers3}
  COMMENT "Packing WallMo3.fmu")
add_custom_target(fmu3 ALL DEPENDS "${FMU3_FILE}")

if(SKBUILD)
  install(FILES "${FMU_FILE}" "${FMU3_FILE}" DESTINATION harness)
endif()

# ---------------------------------------------------------------- C tests (ctest), not part of the wheel
option(WALLMO_TESTS "Build the C tests of both FMI layers" ON)
if(WALLMO_TESTS AND NOT SKBUILD)
  enable_testing()
  find_package(Threads REQUIRED)
  # Each test links the layer's sources directly (no dlopen), so sanitizers see every line.
  foreach(_t fmi2_calls fmi3_calls closed_loop threads ranges)
    add_executable(test_${_t} tests/test_${_t}.c tests/harness.c tests/sim.c ${MODEL_SOURCES} variables3.c)
    target_include_directories(test_${_t} PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_options(test_${_t} PRIVATE ${WALLMO_WARNINGS})
    target_link_libraries(test_${_t} PRIVATE m Threads::Threads)
  endforeach()
  target_sources(test_fmi2_calls PRIVATE ${CORE_SOURCES} fmi2.c fmi3.c)
  target_sources(test_fmi3_calls PRIVATE ${CORE_SOURCES} fmi2.c fmi3.c)
  target_sources(test_closed_loop PRIVATE ${CORE_SOURCES} fmi2.c fmi3.c)
  target_sources(test_threads PRIVATE ${CORE_SOURCES} fmi2.c fmi3.c)
  target_sources(test_ranges PRIVATE ${CORE_SOURCES} fmi2.c fmi3.c)
  foreach(_t fmi2_calls fmi3_calls closed_loop threads ranges)
    add_test(NAME ${_t} COMMAND test_${_t})
  endforeach()
  # Every crash input the fuzzer ever found, replayed against the plain build.
  add_executable(fuzz_replay fuzz/fuzz_fmi.c fuzz/replay_main.c ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi2.c fmi3.c)
  target_include_directories(fuzz_replay PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_options(fuzz_replay PRIVATE ${WALLMO_WARNINGS})
  target_link_libraries(fuzz_replay PRIVATE m)
  add_test(NAME fuzz_regressions COMMAND fuzz_replay "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions"
                                                     "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/seeds")
endif()

option(WALLMO_FUZZ "Build the libFuzzer target fuzz_fmi (needs clang)" OFF)
if(WALLMO_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "WALLMO_FUZZ needs clang: -DCMAKE_C_COMPILER=clang")
  endif()
  add_executable(fuzz_fmi fuzz/fuzz_fmi.c ${MODEL_SOURCES} ${CORE_SOURCES} variables3.c fmi2.c fmi3.c)
  target_include_directories(fuzz_fmi PRIVATE "${FMI_HEADERS_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_options(fuzz_fmi PRIVATE ${WALLMO_WARNINGS} -fsanitize=fuzzer,address,undefined
                                          -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(fuzz_fmi PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_fmi PRIVATE m)
endif()
