// The field options' parsers in process (app/field_option.hpp): units, the refusal of bare
// values that look like nT or gauss, the north,east,down triple and the location.
#include "field_option.hpp"

#include <gtest/gtest.h>

#include <string>

namespace imucal::app {
namespace {

double uT(const std::string& text) {
  auto v = parseFieldValue(text, "--field");
  EXPECT_TRUE(v.ok()) << text << ": " << (v.ok() ? "" : v.error());
  return v.ok() ? v.value() : 0.0;
}

std::string error(const std::string& text, bool allow_negative = false) {
  auto v = parseFieldValue(text, "--field", allow_negative);
  EXPECT_FALSE(v.ok()) << text;
  return v.ok() ? "" : v.error();
}

TEST(FieldValue, TakesMicroteslaNanoteslaAndGauss) {
  EXPECT_DOUBLE_EQ(uT("47.8uT"), 47.8);
  EXPECT_DOUBLE_EQ(uT("47.8\xC2\xB5T"), 47.8);  // µ, the micro sign
  EXPECT_DOUBLE_EQ(uT("47.8\xCE\xBCT"), 47.8);  // μ, the Greek letter
  EXPECT_DOUBLE_EQ(uT("47.8 uT"), 47.8);
  EXPECT_DOUBLE_EQ(uT("47835nT"), 47.835);
  EXPECT_DOUBLE_EQ(uT("0.478G"), 47.8);
  EXPECT_DOUBLE_EQ(uT("0.478gauss"), 47.8);
  EXPECT_DOUBLE_EQ(uT("+47.8"), 47.8);
  EXPECT_DOUBLE_EQ(uT("5"), 5.0);        // the bare range's ends are uT
  EXPECT_DOUBLE_EQ(uT("1000"), 1000.0);
  EXPECT_DOUBLE_EQ(uT("2uT"), 2.0);      // with its unit any magnitude is taken
  EXPECT_DOUBLE_EQ(uT("5000nT"), 5.0);
}

TEST(FieldValue, RefusesBareValuesThatLookLikeAnotherUnit) {
  EXPECT_EQ(error("47835"),
            "--field 47835: a bare number is uT, and 47835 uT is far above the Earth's field (22..67 uT): if it is "
            "in nT, write 47835nT (add the unit: uT, nT or G)");
  EXPECT_EQ(error("0.4784"),
            "--field 0.4784: a bare number is uT, and 0.4784 uT is far below the Earth's field (22..67 uT): if it "
            "is in gauss, write 0.4784G; if it really is uT, write 0.4784uT (add the unit: uT, nT or G); for "
            "field units (|B| = 1), leave --field out");
  EXPECT_NE(error("1000.5").find("write 1000.5nT"), std::string::npos);
  EXPECT_NE(error("4.99").find("write 4.99G"), std::string::npos);
  EXPECT_NE(error("-41690.9", true).find("write -41690.9nT"), std::string::npos);  // a component: |v| judged
  EXPECT_EQ(error("0uT"), "--field 0uT: the field's magnitude must be above 0");
  EXPECT_EQ(error("-47.8uT"), "--field -47.8uT: the field's magnitude must be above 0");
  EXPECT_EQ(error("47.8 T"), "--field '47.8 T': unknown unit 'T': use uT (or µT), nT or G (gauss), e.g. 47.8uT, 47835nT, 0.478G");
  EXPECT_EQ(error("uT"), "--field 'uT': not a number with a unit (e.g. 47.8uT, 47835nT, 0.478G)");
  EXPECT_EQ(error(""), "--field '': not a number with a unit (e.g. 47.8uT, 47835nT, 0.478G)");
  EXPECT_EQ(error("nanuT"), "--field 'nanuT': not a finite number");
  EXPECT_EQ(error("inf"), "--field 'inf': not a finite number");
  auto neg = parseFieldValue("-5.39uT", "--reference", true);
  ASSERT_TRUE(neg.ok());
  EXPECT_DOUBLE_EQ(neg.value(), -5.39);
}

TEST(FieldNed, TakesAUnitPerComponentOrOnceAtTheEnd) {
  const Vec3 lab(22.8257, 5.3939, 41.6909);
  for (const char* text : {"22825.7,5393.9,41690.9nT", "22825.7nT,5393.9nT,41690.9nT", "22.8257,5.3939,41.6909",
                           "22.8257uT, 5.3939uT, 41.6909uT", "0.228257,0.053939,0.416909G",
                           "22825.7nT,5.3939uT,0.416909G"}) {
    auto v = parseFieldNed(text, "--field-ned");
    ASSERT_TRUE(v.ok()) << text << ": " << v.error();
    EXPECT_NEAR((v.value() - lab).norm(), 0.0, 1e-12) << text;
  }
  EXPECT_NE(parseFieldNed("22825.7,5393.9,41690.9", "--field-ned").error().find("write 22825.7,5393.9,41690.9nT"),
            std::string::npos);
  EXPECT_NE(parseFieldNed("0.228,0.054,0.417", "--field-ned").error().find("(the vector's length is judged)"),
            std::string::npos);
  EXPECT_NE(parseFieldNed("1,2", "--field-ned").error().find("expected three components north,east,down"),
            std::string::npos);
  EXPECT_NE(parseFieldNed("22825.7nT,5393.9,41690.9", "--field-ned").error().find("give a unit on every component"),
            std::string::npos);
  EXPECT_NE(parseFieldNed("0,0,0uT", "--field-ned").error().find("the field is zero"), std::string::npos);
  EXPECT_NE(parseFieldNed("1,x,3uT", "--field-ned").error().find("component 2"), std::string::npos);
}

TEST(Location, TakesLatLonAndAnOptionalHeightInKm) {
  auto l = parseLocation("36.9914,-122.0609");
  ASSERT_TRUE(l.ok()) << l.error();
  EXPECT_DOUBLE_EQ(l.value().latitude_deg, 36.9914);
  EXPECT_DOUBLE_EQ(l.value().longitude_deg, -122.0609);
  EXPECT_DOUBLE_EQ(l.value().height_km, 0.0);
  auto h = parseLocation(" -90 , 180 , 0.25 ");
  ASSERT_TRUE(h.ok()) << h.error();
  EXPECT_DOUBLE_EQ(h.value().latitude_deg, -90.0);
  EXPECT_DOUBLE_EQ(h.value().height_km, 0.25);
  EXPECT_EQ(parseLocation("90.0001,0").error(), "--location '90.0001,0': the latitude 90.0001 deg is not in -90..90");
  EXPECT_EQ(parseLocation("0,-180.01").error(), "--location '0,-180.01': the longitude -180.01 deg is not in -180..360");
  // 0..360 east (NOAA's test values) is the same meridian as -180..180.
  EXPECT_DOUBLE_EQ(parseLocation("10,240").value().longitude_deg, -120.0);
  EXPECT_NE(parseLocation("0,0,1,2").error().find("expected LAT,LON or LAT,LON,HEIGHT_KM"), std::string::npos);
  EXPECT_NE(parseLocation("0,0,120m").error().find("the height '120m' is not a number"), std::string::npos);
  EXPECT_NE(parseLocation("0,0,2000").error().find("not m"), std::string::npos);
  EXPECT_NE(parseLocation("nan,0").error().find("the latitude 'nan' is not a number"), std::string::npos);
}

}  // namespace
}  // namespace imucal::app
