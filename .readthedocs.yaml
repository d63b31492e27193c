# Read the Docs: the site as CI builds it (warnings are errors; the tutorials run at build
# time and render their video headless through Mesa's software EGL).
version: 2
build:
  os: ubuntu-24.04
  tools:
    python: "3.11"
  apt_packages:
    - libegl1
    - libegl-mesa0
    - libgl1-mesa-dri
    - libopengl0
sphinx:
  configuration: docs/conf.py
  fail_on_warning: true
python:
  install:
    - method: pip
      path: .
      extra_requirements:
        - docs
