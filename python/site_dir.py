"""Prints where `cmake --install` puts the twosquared package for an install prefix: the interpreter's own
site directory under that prefix where it has one (Debian: /usr/local -> /usr/local/lib/python3.X/dist-packages),
else <prefix>/lib/python3.X/site-packages (then on PYTHONPATH)."""
import os
import site
import sys
import sysconfig

prefix = os.path.abspath(sys.argv[1])
for path in site.getsitepackages():
    if os.path.abspath(path).startswith(prefix.rstrip("/") + "/"):
        print(path)
        break
else:
    print(sysconfig.get_path("platlib", "posix_prefix", vars={"base": prefix, "platbase": prefix}))
