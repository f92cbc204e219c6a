# Command-line tools link the libraries; no library links a tool.
add_subdirectory(bench)
add_subdirectory(sim)
add_subdirectory(daemon)
