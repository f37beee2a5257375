# One place that sets the language standard and the warnings, per target; nothing global.
function(imucal_configure_target target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF)
  target_compile_options(${target} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion>)
endfunction()

# Links tcmalloc into an executable when IMUCAL_TCMALLOC found it (top-level CMakeLists.txt).
# --no-as-needed: nothing calls tcmalloc by name, it replaces malloc by interposition, so the
# linker's --as-needed (Debian's default) would drop it.
function(imucal_use_tcmalloc target)
  if(TARGET PkgConfig::TCMALLOC)
    target_link_libraries(${target} PRIVATE "-Wl,--push-state,--no-as-needed" PkgConfig::TCMALLOC
                                            "-Wl,--pop-state")
  endif()
endfunction()
