// The one source of the precompiled-header carriers (cmake/PrecompiledHeaders.cmake): CMake builds
// a target's precompiled header only for a language the target compiles, so each carrier needs a
// C++ file; it has nothing of its own to compile.
