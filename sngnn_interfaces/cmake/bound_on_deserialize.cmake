# cmake -DFILE=<generated get_compliance__type_support_c.cpp> -DBOUND=<N> -P this file
#
# Jazzy's rosidl_typesupport_fastrtps_c checks the bound of a bounded sequence
# when it serialises (a client cannot send more) but not when it deserialises:
# a request from a client built without the bound was turned into Python
# objects in full before the node could refuse it (issue #25). This adds the
# same check to the deserialisation of GetCompliance_Request.poses, so such a
# request fails in the type support, before any memory or Python object is
# made for its poses. Idempotent; fails the build if the generated code has
# changed shape (then this check must be revisited).
file(READ "${FILE}" text)
set(tag "sngnn_interfaces: bound checked on deserialisation too")
string(FIND "${text}" "${tag}" done)
if(NOT done EQUAL -1)
  return()
endif()
string(FIND "${text}" "bool cdr_deserialize_sngnn_interfaces__srv__GetCompliance_Request(" start)
if(start EQUAL -1)
  message(FATAL_ERROR "bound_on_deserialize: no GetCompliance_Request deserialiser in ${FILE}")
endif()
string(SUBSTRING "${text}" 0 ${start} head)
string(SUBSTRING "${text}" ${start} -1 tail)
set(marker "size_t size = static_cast<size_t>(cdrSize);")
string(FIND "${tail}" "${marker}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "bound_on_deserialize: the poses field's size is not where expected in ${FILE}")
endif()
string(LENGTH "${marker}" n)
math(EXPR after "${at} + ${n}")
string(SUBSTRING "${tail}" 0 ${after} tail_head)
string(SUBSTRING "${tail}" ${after} -1 tail_rest)
set(check "\n    if (size > ${BOUND}) {  // ${tag}\n      fprintf(stderr, \"array size exceeds upper bound\\n\");\n      return false;\n    }")
file(WRITE "${FILE}" "${head}${tail_head}${check}${tail_rest}")
