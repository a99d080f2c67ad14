<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>sizingwb</name>
  <description>Neighborhood-based element sizing control for surface meshing (Owen &amp; Saigal, IMR 1997): smooth sizing functions on CAD faces from boundary layers and curvature, shown as overlays, and a triangulator that follows them.</description>
  <version>0.1.0</version>
  <date>2026-01-01</date>
  <maintainer email="sizingwb@example.invalid">sizingwb developers</maintainer>
  <license>LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://example.invalid/sizingwb</url>
  <icon>resources/icons/sizingwb.svg</icon>
  <freecadmin>0.20</freecadmin>
  <depend type="python">numpy</depend>
  <content>
    <workbench>
      <name>Sizing</name>
      <classname>SizingWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>resources/icons/sizingwb.svg</icon>
      <freecadmin>0.20</freecadmin>
      <tag>meshing</tag>
      <tag>FEM</tag>
    </workbench>
  </content>
</package>
