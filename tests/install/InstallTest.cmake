# The installed tree works on its own (docs/ARCHITECTURE.md section 9): `cmake --install` into a
# fresh prefix, then the installed nbflip finds builtin:bunny beside itself with no
# NBFLIP_DATA_DIR, the dashboard's files are installed beside it, and the installed nbflipd
# prints its usage.
#   cmake -DBUILD=BUILD_DIR -DPREFIX=SCRATCH_DIR -P InstallTest.cmake
file(REMOVE_RECURSE "${PREFIX}")
execute_process(COMMAND "${CMAKE_COMMAND}" --install "${BUILD}" --prefix "${PREFIX}"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc}):\n${out}")
endif()
foreach(f bin/nbflip bin/nbflipd share/nbflip/bunny.obj share/nbflip/web/index.html
          share/nbflip/web/js/app.js share/nbflip/web/vendor/three/build/three.module.js
          share/nbflip/web/examples/index.json)
  if(NOT EXISTS "${PREFIX}/${f}")
    message(FATAL_ERROR "${f} is not installed")
  endif()
endforeach()
execute_process(COMMAND "${CMAKE_COMMAND}" -E env --unset=NBFLIP_DATA_DIR
                        "${PREFIX}/bin/nbflip" sdf builtin:bunny --cell-size 0.25
                        --out "${PREFIX}/bunny.vdb"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT rc EQUAL 0 OR NOT EXISTS "${PREFIX}/bunny.vdb")
  message(FATAL_ERROR "the installed nbflip did not find builtin:bunny (${rc}):\n${out}")
endif()
execute_process(COMMAND "${PREFIX}/bin/nbflipd" --help
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT rc EQUAL 0 OR NOT out MATCHES "--data-dir")
  message(FATAL_ERROR "the installed nbflipd --help failed (${rc}):\n${out}")
endif()
file(REMOVE_RECURSE "${PREFIX}")
