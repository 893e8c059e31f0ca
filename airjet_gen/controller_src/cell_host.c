/* The replay harness on a hosted system (a workstation, a Linux board): prints to stdout. */
#include <stdio.h>

#include "cell_replay.h"

void airjet_put(const char *s) { fputs(s, stdout); }

int main(void) { return airjet_cell_replay(); }
