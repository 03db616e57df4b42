# Project-wide warning flags, applied per target with pixood_warnings(target). C++ sources only: nvcc compiles the
# CUDA sources with its own diagnostics (and the host compiler's -Wall through -Xcompiler).
function(pixood_warnings target)
  target_compile_options(${target} PRIVATE "$<$<COMPILE_LANGUAGE:CXX>:-Wall;-Wextra;-Wpedantic;-Wno-unused-parameter>"
                                           $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall>)
endfunction()
