/* The FMI 3.0 view of the variables: scalars and the two arrays, over the FMI 2.0 scalar table. */
#ifndef AIRJET_FMI3_VARIABLES_H
#define AIRJET_FMI3_VARIABLES_H

#include "model.h"

typedef enum { AIRJET3_FLOAT64, AIRJET3_INT32, AIRJET3_INT8, AIRJET3_BOOLEAN } Variable3Type;
#define AIRJET_INDEPENDENT ((VariableCausality)99)

typedef struct {
    const char *name;
    Variable3Type type;
    VariableCausality causality;
    int first;      /* FMI 2.0 value reference of the (first) element; -1 for time */
    unsigned count; /* array length; 0 for a scalar */
} Variable3Info;

extern const Variable3Info AIRJET_VARIABLES3[];
extern const unsigned AIRJET_N_VARIABLES3;

#endif
