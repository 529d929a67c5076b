"""Read a VTK XML file with VTK itself and list its arrays: used by tflip's output test."""
import vtkmodules.vtkIOXML as xml


def _reader(path):
    kind = path.rsplit(".", 1)[-1]
    reader = {"vtu": xml.vtkXMLUnstructuredGridReader, "vti": xml.vtkXMLImageDataReader,
              "vtp": xml.vtkXMLPolyDataReader}[kind]()
    errors = []
    reader.AddObserver("ErrorEvent", lambda obj, ev: errors.append(ev))
    reader.SetFileName(path)
    reader.Update()
    if errors or reader.GetErrorCode():
        raise RuntimeError(f"VTK could not read {path}: {errors}")
    return reader.GetOutput()


def read(path):
    """Returns (n_points, n_cells, [(array name, 'point'|'cell', components, tuples)])."""
    data = _reader(path)
    arrays = []
    for where, attrs in (("point", data.GetPointData()), ("cell", data.GetCellData())):
        for i in range(attrs.GetNumberOfArrays()):
            a = attrs.GetArray(i)
            arrays.append((a.GetName(), where, a.GetNumberOfComponents(), a.GetNumberOfTuples()))
    return data.GetNumberOfPoints(), data.GetNumberOfCells(), arrays


def values(path, name):
    """The values of one array as VTK reads them, flat (tuple-major); name "points" gives the
    point coordinates."""
    data = _reader(path)
    if name == "points":
        a = data.GetPoints().GetData()
    else:
        a = data.GetPointData().GetArray(name) or data.GetCellData().GetArray(name)
        if a is None:
            raise RuntimeError(f"{path}: no array {name}")
    n, c = a.GetNumberOfTuples(), a.GetNumberOfComponents()
    return [a.GetComponent(i, j) for i in range(n) for j in range(c)]


def meshio_read(path):
    """(points, point-data array names, point coordinates flat) as meshio reads the file."""
    import meshio
    m = meshio.read(path)
    return len(m.points), sorted(m.point_data), [float(x) for x in m.points.ravel()]
