#pragma once
namespace calibench::methods {
/// Registers every method calibench ships with the MethodRegistry. Idempotent.
void register_builtin_methods();
}  // namespace calibench::methods
