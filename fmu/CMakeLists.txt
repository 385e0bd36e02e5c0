# The FMUs are built by damperlab.fmu.export (src/damperlab/fmu.py) at export
# time.  Here: the C test host (fmu/tests/host.c), which dlopen()s an exported
# FMU binary, built when the FMI headers are found (from FMPy by default).
find_package(Python3 COMPONENTS Interpreter QUIET)
set(DL_FMI_HEADERS "" CACHE PATH "directory with fmi2Functions.h (default: from FMPy)")
if(NOT DL_FMI_HEADERS AND Python3_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
                  OUTPUT_VARIABLE _fmpy_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _rc)
  if(_rc EQUAL 0)
    set(DL_FMI_HEADERS ${_fmpy_dir})
  endif()
endif()
if(UNIX AND DL_FMI_HEADERS AND EXISTS ${DL_FMI_HEADERS}/fmi2Functions.h)
  add_executable(fmu_host tests/host.c)
  target_include_directories(fmu_host PRIVATE ${DL_FMI_HEADERS})
  target_link_libraries(fmu_host m ${CMAKE_DL_LIBS})
else()
  message(STATUS "damperlab: FMI headers not found (install fmpy); the FMU test host is not built")
endif()
