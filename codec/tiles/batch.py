"""Batches of whole images: files encoded one task a file, in turn or on a
`dask.distributed` cluster (as the tile sets' tasks run, `codec.tiles.cluster`), each
task taking the encoder's options as one `codec.EncodeOptions`."""
import os

from ..options import EncodeOptions
from .cluster import client_for, encode_file


def encode_files(paths, out_dir, options=None, *, scheduler=None, **keywords):
    """Encode image files (any `codec.io` reads) to ``out_dir/<name>.tri``, one task a
    file. ``options`` and ``keywords`` are `codec.encode`'s: the fields of
    `codec.EncodeOptions`, checked before any task runs. ``scheduler`` (a
    `dask.distributed.Client` or an address) runs the tasks there. Returns the output
    paths, in order."""
    options = EncodeOptions.of(options, **keywords)
    paths = [os.fspath(p) for p in paths]
    os.makedirs(out_dir, exist_ok=True)
    outs = [os.path.join(out_dir, os.path.splitext(os.path.basename(p))[0] + ".tri")
            for p in paths]
    if len(set(outs)) < len(outs):
        raise ValueError("two inputs would be written to the same .tri name")
    if scheduler is None:
        return [encode_file(p, o, options) for p, o in zip(paths, outs)]
    with client_for(scheduler) as client:
        return client.gather(client.map(encode_file, paths, outs, options=options,
                                        pure=False))
