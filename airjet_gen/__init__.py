"""The AirJet FMU generator: the variable table and one emitter per output.

``variables``: the single source of the interface; ``fmi2_xml`` and ``fmi3_xml`` (with
``xml_common``): the model descriptions; ``c_tables``: config.h, layout.c and the FMI 3.0
tables; ``modelica``: the generated Modelica layouts; ``docs``: documentation/;
``fmu``: one layout's FMU folder from all of them.  Standard library only.

``controllers``: the controller exporter of ``airjet export`` / ``airjet bundle`` (freestanding
C, controller FMUs, SSP closed loops; its C in ``controller_src/``), which needs numpy and
``airjet_ctrl`` as well.  The package is installed with the project (``package-dir`` in
pyproject.toml) and imported by name; ``fmu_build/build.py`` and ``fmu_build/generate.py``
import it from beside them when run as scripts.
"""
