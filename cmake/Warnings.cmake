# Project-wide warning flags, applied per target with pixood_warnings(target).
function(pixood_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-unused-parameter)
endfunction()
