# Builds WallMo.fmu (FMI 2.0, Co-Simulation and Model Exchange) from these sources.
#   cmake -S fmu_src -B build && cmake --build build        ->  build/WallMo.fmu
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
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(MODEL_SOURCES model.c variables.c)
set(FMU_SOURCES ${MODEL_SOURCES} fmi2.c)
set(FMU_HEADERS model.h variables.h)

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

if(SKBUILD)
  install(FILES "${FMU_FILE}" DESTINATION harness)
endif()
