import warnings

import pytest

from lbmsk import Subject, SubjectError, SubjectRangeWarning


def test_valid_subject_normalises_fields():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = Subject("M", 25, 1.8, 80, dominant="R", workouts_per_week=2)
    assert (s.sex, s.dominant, s.workouts_per_week, s.skin_temperature) == ("male", "right", 2.0, None)


@pytest.mark.parametrize(
    "fields, name",
    [
        (dict(sex="x"), "sex"),
        (dict(age=17), "age"),
        (dict(age=float("nan")), "age"),
        (dict(height=0.2), "height"),
        (dict(height=180), "height"),
        (dict(mass=5), "mass"),
        (dict(mass="heavy"), "mass"),
        (dict(workouts_per_week=-1), "workouts_per_week"),
        (dict(dominant="both"), "dominant"),
        (dict(skin_temperature=80), "skin_temperature"),
    ],
)
def test_impossible_values_name_the_field(fields, name):
    base = dict(sex="female", age=22, height=1.65, mass=60)
    with pytest.raises(SubjectError) as info:
        Subject(**{**base, **fields})
    message = str(info.value)
    assert f"'{name}'" in message and "\n" not in message


def test_outside_reference_range_builds_and_its_strength_warns():
    from lbmsk.muscle.parameters import mtg_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a Subject alone is not where Eq. 6 extrapolates (issue 27)
        old = Subject("female", 60, 1.65, 60)
        mtg_parameters(Subject("female", 22, 1.65, 60))  # inside every female reference range: no warning
    assert len(old.reference_range_notes()) == 1
    with pytest.warns(SubjectRangeWarning, match="age"):
        mtg_parameters(old)


def test_from_toml_top_level_and_table(tmp_path):
    top = tmp_path / "a.toml"
    top.write_text('sex = "male"\nage = 25\nheight = 1.8\nmass = 80\nskin_temp = 33\n')
    table = tmp_path / "b.toml"
    table.write_text('[subject]\nsex = "male"\nage = 25\nheight = 1.8\nmass = 80\nskin_temperature = 33\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert Subject.from_toml(top) == Subject.from_toml(table)
        assert Subject.from_toml(top).skin_temperature == 33.0


@pytest.mark.parametrize(
    "text, needle",
    [
        ('sex = "male"\nage = 25\nheight = 1.8\n', "'mass'"),
        ('sex = "male"\nage = 25\nheight = 1.8\nmass = 80\nshoe = 9\n', "'shoe'"),
        ("sex = male\n", "TOML"),
        ('sex = "male"\nage = 25\nheight = -1\nmass = 80\n', "'height'"),
    ],
)
def test_bad_toml_names_file_and_field(tmp_path, text, needle):
    path = tmp_path / "subject.toml"
    path.write_text(text)
    with pytest.raises(SubjectError) as info:
        Subject.from_toml(path)
    assert str(path) in str(info.value) and needle in str(info.value)


def test_missing_subject_file(tmp_path):
    with pytest.raises(SubjectError, match="not found"):
        Subject.from_toml(tmp_path / "nope.toml")


def test_toml_round_trip(tmp_path, male):
    path = tmp_path / "s.toml"
    path.write_text(male.to_toml())
    assert Subject.from_toml(path) == male


def test_upper_body_flag_from_toml_and_round_trip(tmp_path):
    path = tmp_path / "hat.toml"
    path.write_text('[subject]\nsex = "female"\nage = 22\nheight = 1.65\nmass = 60\nupper_body = true\n')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        subject = Subject.from_toml(path)
    assert subject.upper_body is True and "upper body" in subject.describe()
    assert "upper_body = true" in subject.to_toml()
    again = tmp_path / "again.toml"
    again.write_text(subject.to_toml())
    assert Subject.from_toml(again) == subject
    plain = Subject("female", 22, 1.65, 60)
    assert plain.upper_body is False and "upper_body" not in plain.to_toml() and "upper body" not in plain.describe()
    assert Subject("female", 22, 1.65, 60, upper_body="yes").upper_body is True  # text sources (CSV manifests)


@pytest.mark.parametrize("value", ["maybe", 1, 2.0, None])
def test_upper_body_flag_must_be_a_boolean(value):
    with pytest.raises(SubjectError, match="'upper_body'"):
        Subject("female", 22, 1.65, 60, upper_body=value)


def test_segment_scale_field_validated_and_round_trips(tmp_path):
    from lbmsk.errors import SubjectError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 30, 1.75, 75.0, segment_scale={"leg": 1.02, "leg_l": 0.98, "pelvis": 1.0})
        assert subject.segment_scale == (("leg_r", 1.02), ("leg_l", 0.98))  # the sided entry wins; 1 is dropped
        assert subject.segment_factor("leg_r") == 1.02 and subject.segment_factor("thigh_r") == 1.0
        assert "leg_r 1.0200" in subject.describe()
        path = tmp_path / "subject.toml"
        path.write_text(subject.to_toml())
        assert Subject.from_toml(path) == subject
        hash(subject)  # the model cache keys on it
        for value, needle in (({"arm_r": 1.1}, "unknown segment 'arm_r'"), ({"thigh": 3.0}, "segment_scale.thigh"),
                              ({"thigh": "long"}, "must be a number"), (1.1, "must be a table")):
            with pytest.raises(SubjectError, match=needle):
                Subject("male", 30, 1.75, 75.0, segment_scale=value)
