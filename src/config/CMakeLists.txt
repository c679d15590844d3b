# The parameter schema (flyvo/config/param.h: what each config struct's description is made
# of, and the range check of every validate()) and the document table and printer built on it.
# No YAML here, so every module may link it.
add_library(flyvo_config STATIC param.cpp table.cpp printer.cpp)
add_library(flyvo::config ALIAS flyvo_config)
flyvo_module_headers(flyvo_config config)
target_link_libraries(flyvo_config PUBLIC flyvo::core flyvo::geometry PRIVATE flyvo::options)

# The YAML reader, the only user of yaml-cpp: binaries that read a config file link it.
add_library(flyvo_config_yaml STATIC yaml/reader.cpp)
add_library(flyvo::config_yaml ALIAS flyvo_config_yaml)
flyvo_module_headers(flyvo_config_yaml config/yaml)
target_link_libraries(flyvo_config_yaml PUBLIC flyvo::config PRIVATE flyvo::yaml flyvo::options)
