# One folder per process; each a thin main over common/.
add_subdirectory(cli)
