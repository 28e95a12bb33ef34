# The fuzz targets, one entry point file each (fuzz/*Fuzz.cpp, LLVMFuzzerTestOneInput), with what
# each needs: sources compiled into it (small server parsers that need no daemon) and libraries.
# Read by fuzz/CMakeLists.txt (the libFuzzer executables of make fuzz) and by tests/regression
# (the same entry points run over tests/regression/<name>/ and fuzz/corpus/<name>/ in make test).
set(NBFLIP_FUZZ_TARGETS scene_parser mesh_upload mesh_reader byte_range last_event_id
    checkpoint_reader)

set(NBFLIP_FUZZ_scene_parser_SOURCES fuzz/SceneParserFuzz.cpp)
set(NBFLIP_FUZZ_scene_parser_LIBS nbflip_scene)
# MeshCounts.cpp: the element counts the upload check runs (standard library only).
set(NBFLIP_FUZZ_mesh_upload_SOURCES fuzz/MeshUploadFuzz.cpp server/MeshUpload.cpp
    solver/shapes/MeshCounts.cpp)
set(NBFLIP_FUZZ_mesh_upload_LIBS "")
set(NBFLIP_FUZZ_mesh_reader_SOURCES fuzz/MeshReaderFuzz.cpp)
set(NBFLIP_FUZZ_mesh_reader_LIBS nbflip_shapes)
set(NBFLIP_FUZZ_byte_range_SOURCES fuzz/ByteRangeFuzz.cpp server/ByteRange.cpp)
set(NBFLIP_FUZZ_byte_range_LIBS "")
set(NBFLIP_FUZZ_last_event_id_SOURCES fuzz/LastEventIdFuzz.cpp server/LastEventId.cpp)
set(NBFLIP_FUZZ_last_event_id_LIBS "")
set(NBFLIP_FUZZ_checkpoint_reader_SOURCES fuzz/CheckpointReaderFuzz.cpp)
set(NBFLIP_FUZZ_checkpoint_reader_LIBS nbflip_io)

# nbflip_fuzz_entry_point(TARGET NAME): adds fuzz target NAME's sources and libraries to TARGET.
function(nbflip_fuzz_entry_point target name)
  foreach(src IN LISTS NBFLIP_FUZZ_${name}_SOURCES)
    target_sources(${target} PRIVATE "${CMAKE_SOURCE_DIR}/${src}")
  endforeach()
  target_include_directories(${target} PRIVATE "${CMAKE_SOURCE_DIR}")
  target_compile_options(${target} PRIVATE ${NBFLIP_WARNINGS})
  target_link_libraries(${target} PRIVATE ${NBFLIP_FUZZ_${name}_LIBS})
endfunction()
