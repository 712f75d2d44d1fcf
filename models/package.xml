<?xml version="1.0"?>
<package format="2">
  <name>cmms_drake</name>
  <version>0.1.0</version>
  <description>Models of the cmms_drake reference scenario (Moon and Ahmad, Sec. 5).</description>
  <maintainer email="cmms_drake@example.invalid">cmms_drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
