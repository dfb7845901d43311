"""The studies a scene can ask for, by ``study.type``: one module each, ending with ``STUDY = Study(...)``.

``base`` says what a study is (``Study``) and holds what every study's summary shares;
``registry`` lists the studies and checks a scene is within a study's scope. Nothing is
imported here, so a study module can be imported without the others.
"""
