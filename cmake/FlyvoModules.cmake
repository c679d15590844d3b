# Each library target owns one public header subtree, include/flyvo/<module>/, and exports only
# that one, so that including a header of a module a target does not link is a compile error.
#
# include/ itself is never on an include path. Instead every module gets its own include root
# in the build tree, holding links to its own headers and nothing else:
#   <build>/module-headers/<target>/flyvo/<module>/<header>.h -> include/flyvo/<module>/<header>.h
# A consumer sees a module's headers only through a link to that module's target (PUBLIC links
# carry them on, as usual). Headers in folders below a subtree belong to the targets that own
# those folders (hal/ and hal/v4l2/, say), so a subtree's links cover its own folder only.
#
# scripts/check-layers.py checks the same rule from the sources, including that a public header
# includes only what its target links PUBLIC; flyvo_write_layers() gives it the build graph.

# flyvo_module_headers(target module): `target` owns include/flyvo/<module>/ (module may be a
# path such as hal/v4l2).
function(flyvo_module_headers target module)
  set(src_dir ${PROJECT_SOURCE_DIR}/include/flyvo/${module})
  if(NOT IS_DIRECTORY ${src_dir})
    message(FATAL_ERROR "flyvo_module_headers(${target} ${module}): no folder include/flyvo/${module}")
  endif()
  set(root ${PROJECT_BINARY_DIR}/module-headers/${target})
  set(dst_dir ${root}/flyvo/${module})
  # A header added or removed re-runs the configure step, which lays the links anew.
  file(GLOB headers CONFIGURE_DEPENDS LIST_DIRECTORIES false ${src_dir}/*.h)
  file(REMOVE_RECURSE ${root})
  file(MAKE_DIRECTORY ${dst_dir})
  foreach(header IN LISTS headers)
    get_filename_component(name ${header} NAME)
    file(CREATE_LINK ${header} ${dst_dir}/${name} SYMBOLIC)
  endforeach()
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    target_include_directories(${target} INTERFACE ${root})
  else()
    target_include_directories(${target} PUBLIC ${root})
  endif()
  set_property(TARGET ${target} PROPERTY FLYVO_MODULE ${module})
endfunction()

# The real target behind a name (an alias such as flyvo::vision resolves to flyvo_vision); empty
# for names that are not targets of this build (flags, system libraries).
function(_flyvo_real_target out name)
  set(real "")
  if(TARGET ${name})
    get_target_property(aliased ${name} ALIASED_TARGET)
    if(aliased)
      set(real ${aliased})
    else()
      set(real ${name})
    endif()
  endif()
  set(${out} ${real} PARENT_SCOPE)
endfunction()

function(_flyvo_collect_targets out dir)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    _flyvo_collect_targets(sub_targets ${sub})
    list(APPEND targets ${sub_targets})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# flyvo_write_layers(file): one block per target of this project, for scripts/check-layers.py:
#   target NAME
#   module SUBTREE            (only for targets that own one)
#   dir SOURCE_DIR
#   source FILE               (one line each, absolute)
#   public DEP / private DEP  (direct links to other targets of this build)
function(flyvo_write_layers file)
  _flyvo_collect_targets(targets ${PROJECT_SOURCE_DIR})
  set(text "")
  foreach(target IN LISTS targets)
    get_target_property(type ${target} TYPE)
    if(NOT type MATCHES "^(STATIC_LIBRARY|SHARED_LIBRARY|OBJECT_LIBRARY|INTERFACE_LIBRARY|EXECUTABLE)$")
      continue()
    endif()
    string(APPEND text "target ${target}\n")
    get_target_property(module ${target} FLYVO_MODULE)
    if(module)
      string(APPEND text "module ${module}\n")
    endif()
    get_target_property(dir ${target} SOURCE_DIR)
    string(APPEND text "dir ${dir}\n")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(sources ${target} SOURCES)
      foreach(source IN LISTS sources)
        if(source MATCHES "^\\$<")  # generator expressions: object files, not sources
          continue()
        endif()
        cmake_path(ABSOLUTE_PATH source BASE_DIRECTORY ${dir} NORMALIZE OUTPUT_VARIABLE abs)
        string(APPEND text "source ${abs}\n")
      endforeach()
      get_target_property(all_links ${target} LINK_LIBRARIES)
    else()
      set(all_links "")
    endif()
    get_target_property(public_links ${target} INTERFACE_LINK_LIBRARIES)
    foreach(kind public all)
      foreach(link IN LISTS ${kind}_links)
        if(link MATCHES "^\\$<LINK_ONLY:")  # a PRIVATE link of a static library
          continue()
        endif()
        _flyvo_real_target(real ${link})
        if(real)
          if(kind STREQUAL "public")
            string(APPEND text "public ${real}\n")
          else()
            string(APPEND text "private ${real}\n")
          endif()
        endif()
      endforeach()
    endforeach()
  endforeach()
  file(WRITE ${file} "${text}")
endfunction()
