// robin_pin._core: the compiled core. Each part binds its own functions (bind_<part>).
#include "common.hpp"

#define ROBIN_PART(name) void bind_##name(nb::module_& m);
#include "parts.inc"
#undef ROBIN_PART

NB_MODULE(_core, m) {
  m.doc() = "robin_pin's compiled core (C++, Pinocchio, Eigen)";
  m.attr("PINOCCHIO_VERSION") = ROBIN_PINOCCHIO_VERSION;  // the pin release built against
  m.attr("SOURCES") = ROBIN_CORE_SOURCES;  // the fingerprint of src/robin_core
#define ROBIN_PART(name) bind_##name(m);
#include "parts.inc"
#undef ROBIN_PART
}
