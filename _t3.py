import numpy as np, geotri, time, warnings, tempfile, os
from geotri import tiled
rng=np.random.default_rng(1)
def main():
    pts=rng.random((50000,3))*[1000,1000,50]+[500000,5e6,0]
    d=tempfile.mkdtemp()
    t0=time.time()
    job=tiled.build_tin(pts, tile_size=250, output=os.path.join(d,"out"), workers=2, processes=True)
    print(time.time()-t0, job.triangles, job.retries, job.dashboard, job.peak_memory/1e6)
    print(sorted(os.listdir(os.path.join(d,"out")))[:5], os.listdir(d))
    single=geotri.tin.build_tin(pts)
    ref=set(frozenset(t) for t in single.source_index[single.triangles].tolist())
    got=tiled.read_triangles(os.path.join(d,"out"))
    print(len(got), len(single), set(frozenset(t) for t in got.tolist())==ref)
    tri=tiled.read_triangulation(os.path.join(d,"out")); tri.validate(); print("valid", len(tri))
    import pyarrow.dataset as ds
    print(ds.parquet_dataset(os.path.join(d,"out","_metadata")).to_table().num_rows)
    
if __name__=="__main__": main()