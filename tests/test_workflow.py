"""The association run: what it keeps in memory while it writes."""

from pathlib import Path

import pcassoc.workflow as workflow
from pcassoc.workflow import AssociationOptions, associate

STREET = Path(__file__).parents[1] / "samples" / "street"


def test_the_search_grid_is_gone_before_the_links_are_written(monkeypatch, tmp_path):
    scenes, index_at_write = [], []
    link_scene, write_links = workflow.link_scene, workflow.write_links

    def link_scene_kept(*args, **kwargs):
        scenes.append(link_scene(*args, **kwargs))
        return scenes[-1]

    def write_links_looking(*args, **kwargs):
        index_at_write.append(dict(scenes[-1].candidates.index))
        return write_links(*args, **kwargs)

    monkeypatch.setattr(workflow, "link_scene", link_scene_kept)
    monkeypatch.setattr(workflow, "write_links", write_links_looking)
    result = associate([STREET / "street_lidar.laz"], STREET / "ps_street.csv", tmp_path,
                       AssociationOptions(facets=None, ellipsoids=False))
    assert index_at_write == [{}]
    assert (tmp_path / "links.csv").exists() and len(result.links) == 438
