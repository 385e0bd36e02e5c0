cmake_minimum_required(VERSION 3.18)
project(damperlab C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# The core's sources are the .c files directly in core/src (one list: the same
# glob is what damperlab.fmu.export and tests/test_core_c.py compile).  Element
# kinds (core/src/elements/<kind>.c) are included by core/src/elements.c.
file(GLOB DL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/src/*.c)

# The core as an object library: the Python binding and every FMU link the
# same objects, so an equation exists exactly once.
add_library(dl_core OBJECT ${DL_CORE_SOURCES})
target_include_directories(dl_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include)
# -O3: about 10 % fewer instructions than -O2 on the 8 mm @ 30 Hz run (callgrind),
# with bit-identical results (no fast-math: IEEE order of operations is kept).
# -fno-math-errno: sqrt becomes one instruction, without the errno path (the core
# never reads errno): 1.3 % fewer instructions on the same run, the same bits.
# The FMU sources are compiled with the same flags (damperlab.fmu.build_binary).
if(NOT MSVC)
  target_compile_options(dl_core PRIVATE -Wall -Wextra -O3 -fno-math-errno)
endif()

# Shared library loaded by the Python package through ctypes.
add_library(damperlab_core SHARED $<TARGET_OBJECTS:dl_core>)
target_include_directories(damperlab_core PUBLIC core/include)
if(UNIX)
  target_link_libraries(damperlab_core m)
endif()

# C tests (diffed against committed answers).
option(DL_BUILD_TESTS "build the C tests" ON)
if(DL_BUILD_TESTS AND NOT SKBUILD)
  enable_testing()
  add_executable(test_core core/tests/test_core.c $<TARGET_OBJECTS:dl_core>)
  target_include_directories(test_core PRIVATE core/include)
  target_link_libraries(test_core m)
  add_test(NAME core COMMAND test_core)
endif()

if(SKBUILD)
  install(TARGETS damperlab_core LIBRARY DESTINATION damperlab RUNTIME DESTINATION damperlab)
endif()
if(SKBUILD)
  install(DIRECTORY dampers/ DESTINATION damperlab/dampers FILES_MATCHING PATTERN "*.toml")
  install(DIRECTORY vehicles/ DESTINATION damperlab/vehicles FILES_MATCHING PATTERN "*.toml")
endif()

# FMU wrappers (fmu/): the FMUs themselves are compiled by damperlab.fmu.export;
# CMake builds only the C test host (fmu/tests/host.c) when FMPy's FMI headers
# are found.  The Python build (SKBUILD) does not need it.
option(DL_BUILD_FMU "build the FMU wrappers and the C test host" ON)
if(DL_BUILD_FMU AND NOT SKBUILD AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fmu/CMakeLists.txt)
  add_subdirectory(fmu)
endif()
# The core and wrapper sources go into the package so that
# damperlab.fmu.export can compile FMUs (and source FMUs) after installation.
if(SKBUILD)
  install(DIRECTORY core/ DESTINATION damperlab/_csrc/core FILES_MATCHING PATTERN "*.c" PATTERN "*.h")
  install(DIRECTORY fmu/ DESTINATION damperlab/_csrc/fmu FILES_MATCHING PATTERN "*.c" PATTERN "*.h")
endif()
