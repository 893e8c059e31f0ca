/*
 * The registry of live handles: every instance and every FMU state an FMI function returns
 * is entered here, and removed when it is freed.  A handle is looked up before it is ever
 * dereferenced, so an unknown, freed or garbage pointer is refused without reading the memory
 * it points to.  Two sets: instances and states (a state passed as an instance, or the
 * reverse, is unknown to the set asked).
 *
 * The sets are fixed-size open-addressing hash tables of pointers, updated and read with
 * atomic operations (GCC/Clang builtins; mingw included), so instances in different threads
 * may be created, used and freed concurrently without a lock.  A lookup is a hash and, in
 * the common case, one load: it costs nothing next to a doStep.  This is the FMU's only
 * process-wide mutable state.
 */
#ifndef AIRJET_REGISTRY_H
#define AIRJET_REGISTRY_H

/* Most handles of each kind alive at once in one process. */
#define AJ_REGISTRY_CAPACITY 4096

typedef enum { AJ_REG_INSTANCE = 0, AJ_REG_STATE = 1 } AjRegistryKind;

/* Enter a handle; 0, or -1 when AJ_REGISTRY_CAPACITY handles of its kind are alive already. */
int aj_registry_add(AjRegistryKind kind, const void *handle);
/* 1 if the handle is alive (entered and not removed), else 0; never dereferences it. */
int aj_registry_has(AjRegistryKind kind, const void *handle);
/* Remove a handle (nothing happens for one that is not there). */
void aj_registry_remove(AjRegistryKind kind, const void *handle);
/* Call f(handle, arg) for every live handle of a kind (no order). */
void aj_registry_each(AjRegistryKind kind, void (*f)(void *handle, void *arg), void *arg);

#endif
