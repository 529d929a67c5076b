"""Read a VTK XML file with VTK itself and list its arrays: used by tflip's output test."""
import vtkmodules.vtkIOXML as xml


def read(path):
    """Returns (n_points, n_cells, [(array name, 'point'|'cell', components, tuples)])."""
    kind = path.rsplit(".", 1)[-1]
    reader = {"vtu": xml.vtkXMLUnstructuredGridReader, "vti": xml.vtkXMLImageDataReader,
              "vtp": xml.vtkXMLPolyDataReader}[kind]()
    errors = []
    reader.AddObserver("ErrorEvent", lambda obj, ev: errors.append(ev))
    reader.SetFileName(path)
    reader.Update()
    if errors or reader.GetErrorCode():
        raise RuntimeError(f"VTK could not read {path}: {errors}")
    data = reader.GetOutput()
    arrays = []
    for where, attrs in (("point", data.GetPointData()), ("cell", data.GetCellData())):
        for i in range(attrs.GetNumberOfArrays()):
            a = attrs.GetArray(i)
            arrays.append((a.GetName(), where, a.GetNumberOfComponents(), a.GetNumberOfTuples()))
    return data.GetNumberOfPoints(), data.GetNumberOfCells(), arrays
