/* What every learning FMU's Dynamic (fmi2_shell.h) begins with: a check of its layout, this build's. */
#ifndef AIRJET_FMI2_SHELL_STATE_H
#define AIRJET_FMI2_SHELL_STATE_H

#include <stdint.h>

#define STATE_MAGIC 0x414c5354u /* "ALST" */
#define STATE_VERSION 3u /* 3: the FMU's mode in the header (a restore puts the FMU back in it) */
#define DYNAMIC_HEADER uint32_t magic, version, kind_magic, bytes, mode

#endif
