# One folder per process; each a thin main over common/. services/shared holds the flag parsing,
# progress bar and service flags they share.
add_subdirectory(api)
add_subdirectory(cli)
add_subdirectory(learner)
add_subdirectory(worker)
